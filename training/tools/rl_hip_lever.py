"""How hard the hip lever (`training.hip.TrunkTiltTask`) hits: a held trunk command from standing.

    python -m training.tools.rl_hip_lever [--commands 0,0.3,1,-1] [--steps 45]

For each command u (pitch, then roll), a standing robot (seed 3, no push, double
support until the first swing at 0.5 s) holds the trunk command u from its first
control step with nothing else acting (the footstep and ankle components at 0) for
``--steps`` control steps (10 ms each); from the simulator's 1 kHz contact truth:
the total normal support force as a multiple of the robot's weight (payload included),
its minimum and maximum; the range of the right foot's CoP along the command's axis
[m] (x for pitch, y for roll; sole centre 0, the sole is 0.24 m x 0.15 m); the largest
tilt of either foot [rad]; and the whole CoM's displacement along the axis at the end
beyond the one the walk makes with u = 0 [m] (the plan starts shifting the weight to the
left foot before 0.5 s).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from suralp_env import substeps
from training.experiment import ARM, PRESETS, make_arm_env
from training.hip import TrunkTiltTask
from training.tools._cli import fail, parser

GRAVITY_M_S2 = 9.81


def _foot_tilt(quat_wxyz: np.ndarray) -> float:
    """The angle between a foot's sole normal and the vertical [rad]."""
    w, x, y, _ = quat_wxyz
    return float(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))


def lever_row(u: float, axis: int, steps: int) -> dict:
    """The measurements of one held command (module docstring); ``axis`` 0 pitch, 1 roll."""
    calm = dataclasses.replace(
        PRESETS["quick"],
        task_overrides=(("max_episode_steps", steps + 10), ("pushes_per_episode", 0)),
    )
    env, _ = make_arm_env(ARM["imu-ankle"], calm, {"attitude_kp": 0.02, "kp": 0.5, "kd_s": 0.4})
    env = TrunkTiltTask(env)
    env.reset(seed=3)
    inner = env.unwrapped
    weight = (inner.robot.total_mass_kg + inner.payload_kg) * GRAVITY_M_S2
    a = np.zeros(6)
    a[4 + axis] = u
    fz, cop, tilt, com0 = [], [], 0.0, None
    for _ in range(steps):
        _, _, term, _, _ = env.step(a)
        t = substeps(env)["truth"]
        com0 = t["com_pos"][0] if com0 is None else com0
        fz.append(t["foot_force_in_world"][..., 2].sum(axis=1) / weight)
        right = t["cop_in_foot"][:, axis]  # the right foot's (x, y): columns 0, 1
        cop.append(right[t["contact"][:, 0] > 0])
        tilt = max(tilt, *(_foot_tilt(q) for q in t["foot_quat"][:, :, :].reshape(-1, 4)))
        if term:
            break
    fz_all, cop_all = np.concatenate(fz), np.concatenate(cop)
    shift = float(t["com_pos"][-1, axis] - com0[axis])
    env.close()
    return {
        "axis": "pitch" if axis == 0 else "roll",
        "u": u,
        "support_min_weights": float(fz_all.min()),
        "support_max_weights": float(fz_all.max()),
        "cop_range_m": [float(cop_all.min()), float(cop_all.max())] if cop_all.size else None,
        "foot_tilt_max_rad": tilt,
        "com_shift_m": shift,
        "fell": bool(term),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.rl_hip_lever", __doc__)
    ap.add_argument("--commands", default="0,0.3,1,-1", help="held commands u in [-1, 1]")
    ap.add_argument("--steps", type=int, default=45, help="control steps held (10 ms each)")
    args = ap.parse_args(argv)
    try:
        commands = [float(c) for c in args.commands.split(",") if c.strip()]
    except ValueError:
        fail(ap, f"--commands must be numbers, got {args.commands!r}")
    if not commands or not all(-1.0 <= c <= 1.0 for c in commands):
        fail(ap, f"--commands must be in [-1, 1], got {args.commands!r}")
    if args.steps < 1:
        fail(ap, f"--steps must be >= 1, got {args.steps}")
    print("| axis | u | support force, weights (min-max) | right CoP along the axis, m | "
          "max foot tilt, rad | CoM shift beyond u = 0, m |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for axis in (0, 1):
        calm = lever_row(0.0, axis, args.steps)["com_shift_m"]
        for u in commands:
            r = lever_row(u, axis, args.steps)
            r["com_shift_m"] -= calm
            lo_hi = r["cop_range_m"]
            cop = "-" if lo_hi is None else f"{lo_hi[0]:+.3f} to {lo_hi[1]:+.3f}"
            print(f"| {r['axis']} | {u:g} | {r['support_min_weights']:.2f}-"
                  f"{r['support_max_weights']:.2f} | {cop} | {r['foot_tilt_max_rad']:.3f} | "
                  f"{r['com_shift_m']:+.4f}{' (fell)' if r['fell'] else ''} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
