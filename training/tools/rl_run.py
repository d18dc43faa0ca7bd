"""Train or continue one residual run: ``python -m training.tools.rl_run``.

    python -m training.tools.rl_run --feedback none --seed 0 --run-dir out/rl/none-s0 \
        [--preset pilot|small] [--steps N] [--stop-after N] [key=value ...]

Started again on the same folder, a run continues from its last checkpoint
(`training.rl_train`); a finished run is left as it is. ``--stop-after N`` stops
after the first checkpoint at or beyond N steps (what a killed session leaves).
"""

from __future__ import annotations

import json

from training.config import FEEDBACKS
from training.experiment import git_commit
from training.rl_train import BASE_SUMMARY, PRESETS, base_params, residual_config, run
from training.tools._cli import parser


def main(argv: list[str] | None = None) -> int:
    ap = parser("training.tools.rl_run", __doc__)
    ap.add_argument("--feedback", choices=FEEDBACKS, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--run-dir", required=True)
    ap.add_argument("--preset", choices=sorted(PRESETS), default="pilot")
    ap.add_argument("--steps", type=int, default=None, help="override n_timesteps")
    ap.add_argument("--stop-after", type=int, default=None)
    ap.add_argument(
        "--base-summary",
        default=str(BASE_SUMMARY),
        help="summary.json holding controller (b)'s gains",
    )
    ap.add_argument("overrides", nargs="*", metavar="key=value")
    args = ap.parse_args(argv)
    if args.seed < 0:
        ap.error(f"--seed must be >= 0, got {args.seed}")
    base = base_params(args.base_summary)
    overrides = list(args.overrides)
    if args.steps is not None:
        overrides.append(f"n_timesteps={args.steps}")
    cfg = residual_config(args.preset, overrides, attitude_kp=base["attitude_kp"])
    out = run(
        args.feedback,
        args.seed,
        args.run_dir,
        cfg,
        base,
        stop_after=args.stop_after,
        commit=git_commit(),
    )
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
