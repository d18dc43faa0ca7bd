"""How far a finished residual policy moves from controller (b): its deterministic residual.

    python -m training.tools.rl_residual OUT/runs/none-s0 [OUT/runs/none-s1 ...] [--episodes 5]

Each run's final policy (`training.rl_checkpoint.load_policy`) acts deterministically
on the first ``--episodes`` test walks (seeds 2000000 onwards, the walks its test
used); every control step's residual r (task units: footstep x, y at 0.10 m, ankle
pitch, roll at 0.05 rad per unit; with the hip action, trunk pitch and roll after them)
is recorded before the base controller's action is added. Printed per run: the RMS and
the largest |r| per dimension, and the share of steps where any |r| exceeds 0.1 (the
exploration noise's std was 0.08). A policy that learnt nothing beyond its zero
initialisation shows RMS ~0; one the anchor or the action penalty pins to (b) shows a
small RMS; the test's paired differences say whether what it does move helps.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from suralp_env.cli import positive_int
from training.experiment import TEST_SEED
from training.tools._cli import USER_ERRORS, fail, parser


def residual_stats(run_dir: Path, episodes: int) -> dict:
    """Residual statistics of one run's final deterministic policy (module docstring)."""
    from training.envs import make_env
    from training.rl_checkpoint import load_policy

    factory, cfg, extra = load_policy(run_dir)
    env = make_env(extra["feedback"], cfg.task, pushes_per_episode=cfg.eval.pushes_per_episode)
    ctrl = factory(env)
    res, falls = [], 0
    for seed in range(TEST_SEED, TEST_SEED + episodes):
        obs, _ = env.reset(seed=seed)
        ctrl.reset()
        while True:
            action = ctrl(obs)
            res.append(ctrl.last_residual)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                falls += bool(info.get("fell")) or bool(info.get("diverged"))
                break
    env.close()
    r = np.asarray(res)
    return {
        "run": str(run_dir),
        "episodes": episodes,
        "falls": falls,
        "steps": len(r),
        "rms": np.sqrt((r**2).mean(axis=0)).tolist(),
        "max_abs": np.abs(r).max(axis=0).tolist(),
        "share_above_0.1": float((np.abs(r) > 0.1).any(axis=1).mean()),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.rl_residual", __doc__)
    ap.add_argument("runs", type=Path, nargs="+", help="finished run folders")
    ap.add_argument("--episodes", type=positive_int, default=5,
                    help="test walks per run (default: %(default)s)")  # fmt: skip
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = ap.parse_args(argv)
    try:
        rows = [residual_stats(d, args.episodes) for d in args.runs]
    except USER_ERRORS as exc:
        fail(ap, exc)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(
        "| run | walks (falls) | steps | RMS residual (x, y, pitch, roll[, trunk pitch, "
        "trunk roll]) | max abs | any abs > 0.1 |"
    )
    print("|---|---|---|---|---|---|")
    for row in rows:
        rms = ", ".join(f"{v:.3f}" for v in row["rms"])
        mx = ", ".join(f"{v:.2f}" for v in row["max_abs"])
        print(
            f"| {row['run']} | {row['episodes']} ({row['falls']}) | {row['steps']} | {rms} | "
            f"{mx} | {100 * row['share_above_0.1']:.1f}% |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
