"""Where the estimator's error goes after a trunk push, per estimator preset.

    python -m wrappers.tools.push_response [--episodes 5]
        [--presets paper,full-dynamics,effort-aware]
        [--pushes 250 500] [--after 0.3 2.0] [--out docs/results/push_response.md]

Runs the estimated-force env (`SuralpWalkEstimatedForces-v0`, the scripted walker,
zero action) on seeded episodes with random trunk pushes (U(lo, hi) N, 0.1 s,
one every 2-4 s), the same episodes for every preset, and splits each 1 kHz
sample's corner-force error into what the IMU and encoders constrain and what
they do not:

- ``total``: the error of the summed normal force of both feet, N (Newton's law
  on the whole robot: the accelerometer sees it);
- ``split``: half the error of the right-minus-left difference of the feet's
  normal forces, N (the load split between the feet: free in double support for a
  wrench-only estimator);
- ``contact != plan``: the share of samples whose true contact state (a foot
  carrying more than ``suralp_env.physics.MIN_NORMAL_FORCE_N``) differs from the
  gait schedule the ``paper`` preset relies on.

Each is given over the samples ``--after`` seconds after a push started (the
push's aftermath) and over the samples from 0.5 s to the first push (the
undisturbed walk), both without the last 0.5 s of an episode that fell, as RMS
over the pooled samples of all episodes.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import wrappers
from estimator import EstimatorConfig
from suralp_env import substeps
from suralp_env.cli import command_line, float_range, parser, positive_int, user_errors


def rollout_errors(preset: str, seed: int, push_range_n: tuple[float, float]) -> dict:
    """One scripted episode; per-sample arrays of the estimator's error and context.

    Returns a dict of (n,) arrays: ``t_s``, ``corner_sq`` (mean squared corner
    error, N^2), ``total`` and ``split`` errors (N), ``pushed`` and
    ``contact_off_plan`` flags; and ``fell``.
    """
    env = gym.make(
        wrappers.FEEDBACK_IDS["estimated"], estimator_config=preset, push_force_range_n=push_range_n
    )
    try:
        env.reset(seed=seed)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        est, true, pushed, contact, planned = [], [], [], [], []
        while True:
            *_, terminated, truncated, info = env.step(zero)
            sub = substeps(env)  # the step's 1 kHz arrays
            if "estimated_corner_forces_substeps" not in sub:  # diverged: no samples
                break
            est.append(sub["estimated_corner_forces_substeps"])
            true.append(sub["truth"]["corner_forces"])
            pushed.append(np.any(sub["truth"]["push_force"] != 0.0, axis=1))
            contact.append(sub["truth"]["contact"])
            planned.append(sub["planned_contact"])
            if terminated or truncated:
                break
        dt = env.unwrapped.robot.timestep_s
    finally:
        env.close()
    est, true = np.concatenate(est), np.concatenate(true)
    n = est.shape[1] // 2
    d_right = est[:, :n].sum(1) - true[:, :n].sum(1)
    d_left = est[:, n:].sum(1) - true[:, n:].sum(1)
    return {
        "t_s": np.arange(len(est)) * dt,
        "corner_sq": np.mean((est - true) ** 2, axis=1),
        "total": d_right + d_left,
        "split": 0.5 * (d_right - d_left),
        "pushed": np.concatenate(pushed),
        "contact_off_plan": np.any(np.concatenate(contact) != np.concatenate(planned), axis=1),
        "fell": bool(info.get("fell", False) or info.get("diverged", False)),
    }


START_S = 0.5
"""The 'before' window starts here: the smoother starts from zero at reset."""
FALL_MARGIN_S = 0.5
"""Both windows leave out the last this-many seconds of an episode that fell."""


def windows(r: dict, after_s: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Masks (n,): samples ``after_s`` after a push start; from `START_S` to the first push.

    Neither holds the last `FALL_MARGIN_S` of an episode that fell (the fall itself).
    """
    t = r["t_s"]
    starts = t[1:][np.diff(r["pushed"].astype(int)) == 1]
    aftermath = np.zeros(len(t), dtype=bool)
    for t0 in starts:
        aftermath |= (t >= t0 + after_s[0]) & (t < t0 + after_s[1])
    before = (t >= START_S) & (t < (starts[0] if len(starts) else np.inf))
    if r["fell"]:
        standing = t < t[-1] - FALL_MARGIN_S
        aftermath &= standing
        before &= standing
    return aftermath, before


def summarize(rows: list[dict], after_s: tuple[float, float]) -> dict[str, float]:
    """RMS figures over the pooled samples of ``rows`` (see the module docstring)."""
    out: dict[str, float] = {}
    masks = [windows(r, after_s) for r in rows]
    for k, name in enumerate(("after", "before")):
        sel = [m[k] for m in masks]

        def pool(key, sel=sel):
            return np.concatenate([r[key][s] for r, s in zip(rows, sel, strict=True)])

        out[f"corner_{name}_n"] = float(np.sqrt(np.mean(pool("corner_sq"))))
        out[f"total_{name}_n"] = float(np.sqrt(np.mean(pool("total") ** 2)))
        out[f"split_{name}_n"] = float(np.sqrt(np.mean(pool("split") ** 2)))
        out[f"off_plan_{name}"] = float(np.mean(pool("contact_off_plan")))
    out["corner_all_n"] = float(np.sqrt(np.mean(np.concatenate([r["corner_sq"] for r in rows]))))
    out["falls"] = float(np.mean([r["fell"] for r in rows]))
    return out


def markdown(results: dict[str, dict], args) -> str:
    lo, hi = args.after
    lines = [
        "# The estimator after trunk pushes",
        "",
        f"Scripted walker, pushes U({args.pushes[0]:g}, {args.pushes[1]:g}) N for 0.1 s every "
        f"2-4 s, seeds {args.seed}-{args.seed + args.episodes - 1} (the same for every preset). "
        f"'after': {lo:g}-{hi:g} s after each push starts; 'before': from {START_S:g} s to the "
        "first push; neither holds the last "
        f"{FALL_MARGIN_S:g} s of an episode that fell. "
        "RMS over the pooled 1 kHz samples.",
        "",
        f"Command: `{args.command}`",
        "",
        "| preset | corner RMSE, whole episodes [N] | corner after / before [N] "
        "| total F_z after / before [N] | R/L split after / before [N] "
        "| contact != plan after / before | falls |",
        "|---|---|---|---|---|---|---|",
    ]
    for preset, s in results.items():
        lines.append(
            f"| {preset} | {s['corner_all_n']:.1f} | {s['corner_after_n']:.1f} / "
            f"{s['corner_before_n']:.1f} | {s['total_after_n']:.1f} / {s['total_before_n']:.1f} | "
            f"{s['split_after_n']:.1f} / {s['split_before_n']:.1f} | "
            f"{100 * s['off_plan_after']:.1f}% / {100 * s['off_plan_before']:.1f}% | "
            f"{100 * s['falls']:.0f}% |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = parser("wrappers.tools.push_response", __doc__)
    ap.add_argument("--episodes", type=positive_int, default=5, help="seeded walks per preset")
    ap.add_argument("--seed", type=int, default=0, help="first episode seed")
    ap.add_argument(
        "--presets",
        default="paper,full-dynamics,effort-aware",
        help="comma-separated estimator presets",
    )
    ap.add_argument(
        "--pushes",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=(250, 500),
        help="push magnitude range, N",
    )
    ap.add_argument(
        "--after",
        type=float,
        nargs=2,
        metavar=("FROM", "TO"),
        default=(0.3, 2.0),
        help="the aftermath window, s after each push starts",
    )
    ap.add_argument("--out", default=None, help="also write the markdown table here")
    args = ap.parse_args(argv)
    float_range(ap, "--pushes", args.pushes)
    if not 0 <= args.after[0] < args.after[1]:
        ap.error(f"--after needs 0 <= FROM < TO, got {args.after}")
    presets = args.presets.split(",")
    with user_errors(ap):
        for preset in presets:
            EstimatorConfig.preset(preset)
    args.command = command_line("wrappers.tools.push_response", argv)
    results = {}
    runs = [(p, args.seed + i) for p in presets for i in range(args.episodes)]
    rows: dict[str, list] = {p: [] for p in presets}
    for preset, seed in tqdm(runs, desc="walks", unit="walk"):
        rows[preset].append(rollout_errors(preset, seed, tuple(args.pushes)))
        if len(rows[preset]) == args.episodes:
            results[preset] = summarize(rows[preset], tuple(args.after))
            tqdm.write(f"{preset} { ({k: round(v, 2) for k, v in results[preset].items()}) }")
    text = markdown(results, args)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
