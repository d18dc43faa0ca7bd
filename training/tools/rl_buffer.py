"""What a SAC run explored: its replay buffer's residuals by window of env steps.

    python -m training.tools.rl_buffer OUT/runs/none-s0 [--window 20000]

Reads the run's latest ``checkpoint.pt`` (`training.rl_checkpoint`) and prints, per
window of env steps, the mean |residual| and the standard deviation per action
dimension (footstep x, y; ankle pitch, roll; task units, 1 = 0.10 m or 0.05 rad)
and the share of residuals within 0.1 of the bounds: a policy that leaves the
critics' data shows as a jump in both.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from training.tools._cli import fail, parser


def buffer_table(run_dir: Path, window: int) -> list[dict]:
    """One row per ``window`` env steps of the run's replay buffer (oldest first)."""
    import torch

    path = Path(run_dir) / "checkpoint.pt"
    doc = torch.load(path, weights_only=False)
    if doc.get("algo", "ppo") != "sac":
        raise ValueError(f"{path} is not a SAC checkpoint: PPO keeps no replay buffer")
    rb = pickle.loads(doc["replay_buffer"])
    if rb.full and rb.pos:
        raise ValueError(f"{path}: the buffer has wrapped; its rows no longer follow the steps")
    rows_used = rb.buffer_size if rb.full else rb.pos  # full at pos 0: exactly filled
    n_envs = rb.actions.shape[1]
    acts = rb.actions[:rows_used].reshape(-1, rb.actions.shape[-1])
    steps = np.repeat(np.arange(rows_used) * n_envs, n_envs)
    rows = []
    for lo in range(0, int(steps.max(initial=0)) + 1, window):
        a = acts[(steps >= lo) & (steps < lo + window)]
        rows.append(
            {
                "steps": [lo, lo + window],
                "transitions": len(a),
                "mean_abs": np.abs(a).mean(axis=0).tolist(),
                "std": a.std(axis=0).tolist(),
                "near_bounds": float((np.abs(a) > 0.9).mean()),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = parser("training.tools.rl_buffer", __doc__)
    ap.add_argument("run_dir", type=Path, help="a SAC run folder (OUT/runs/<feedback>-s<seed>)")
    ap.add_argument("--window", type=int, default=20_000, help="env steps per row")
    args = ap.parse_args(argv)
    if args.window < 1:
        fail(ap, f"--window must be >= 1, got {args.window}")
    try:
        rows = buffer_table(args.run_dir, args.window)
    except (OSError, ValueError) as exc:
        fail(ap, str(exc))
    print("| env steps | transitions | mean abs residual (x, y, pitch, roll) | std | |r| > 0.9 |")
    print("|---|---|---|---|---|")
    for r in rows:
        lo, hi = r["steps"]
        mean = ", ".join(f"{v:.3f}" for v in r["mean_abs"])
        std = ", ".join(f"{v:.3f}" for v in r["std"])
        print(
            f"| {lo}-{hi} | {r['transitions']} | {mean} | {std} | {100 * r['near_bounds']:.1f}% |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
