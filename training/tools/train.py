"""Train one policy: ``python -m training.tools.train --algo ppo --feedback none --seed 0``.

    python -m training.tools.train --algo {ppo,sac} --feedback {none,estimated,sensed} \\
        --seed N [--steps N] [--out out/runs] [--run-dir DIR] [--no-progress] [key=value ...]

The configuration is ``training/configs/<algo>.yml``; the command line only
overrides it (``--steps`` is ``n_timesteps``; ``key=value`` pairs are dotted
config keys, e.g. ``hyperparams.learning_rate=1e-4 vec_env=dummy``). The run
folder (``<out>/<algo>-<feedback>-s<seed>`` unless ``--run-dir``) receives what
`training.train` lists (models, `VecNormalize` statistics, selection
evaluations, the resolved config, the command, TensorBoard logs).
"""

from __future__ import annotations

import argparse
import os

from suralp_env.cli import command_line, positive_int
from training.config import ALGOS, FEEDBACKS, load_config
from training.tools._cli import USER_ERRORS, fail, parser
from training.train import train

MODULE = "training.tools.train"


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser (module docstring)."""
    ap = parser(MODULE, __doc__)
    ap.add_argument("--algo", choices=ALGOS, default="ppo", help="the SB3 algorithm")
    ap.add_argument("--feedback", choices=FEEDBACKS, required=True, help="feedback condition")
    ap.add_argument("--seed", type=int, default=0, help="training seed (>= 0)")
    ap.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        help="env steps, overrides n_timesteps (default: the config's)",
    )
    ap.add_argument("--out", default="out/runs", help="parent folder of the run folder")
    ap.add_argument(
        "--run-dir", default=None, help="the run folder itself (default: <out>/<algo>-<fb>-s<seed>)"
    )
    ap.add_argument(
        "--config", default=None, help="YAML file instead of training/configs/<algo>.yml"
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config keys")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.seed < 0:
        fail(ap, f"--seed must be >= 0, got {args.seed}")
    overrides = list(args.overrides)
    if args.steps is not None:
        overrides.append(f"n_timesteps={args.steps}")
    try:
        cfg = load_config(args.algo, overrides, path=args.config)
    except USER_ERRORS as e:
        fail(ap, e)
    run_dir = args.run_dir or os.path.join(args.out, f"{args.algo}-{args.feedback}-s{args.seed}")
    run = train(
        cfg,
        args.feedback,
        args.seed,
        run_dir,
        command=command_line(MODULE, argv),
        progress_bar=not args.no_progress,
    )
    print(f"run folder: {run}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
