"""Training throughput (env frames/s) per feedback condition, in one run.

    python -m training.tools.throughput [--algo ppo|sac] [--steps 4096] [--vec-env subproc,dummy]
        [--feedback none,estimated,sensed] [key=value ...]

For each condition and vec-env kind, builds the training setup of
``training/configs/<algo>.yml`` (same envs, `VecNormalize`, network; no evaluation
callback) and times ``model.learn(steps)``: env stepping, policy inference and the
gradient updates, after construction. Prints a Markdown table of frames/s.
"""

from __future__ import annotations

import argparse
import time

from tqdm.auto import tqdm

from suralp_env.cli import positive_int
from training.config import FEEDBACKS, TrainConfig, load_config
from training.tools._cli import USER_ERRORS, fail, parser
from training.train import build_model, make_normalized_venv


def measure(cfg: TrainConfig, feedback: str, steps: int) -> float:
    """Frames/s of ``model.learn(steps)`` for one condition (construction excluded)."""
    import torch

    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    torch.set_num_threads(cfg.torch_threads)
    venv = make_normalized_venv(cfg, feedback, seed=0, monitor_dir=None)
    try:
        model = build_model(cfg, venv, seed=0, tensorboard_log=None)
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps, progress_bar=False)
        return model.num_timesteps / (time.perf_counter() - t0)
    finally:
        venv.close()


def _choices(*allowed: str):
    """An argparse type: a comma-separated list of ``allowed`` names."""

    def parse(text: str) -> list[str]:
        names = [t for t in text.split(",") if t]
        bad = [n for n in names if n not in allowed]
        if bad or not names:
            raise argparse.ArgumentTypeError(
                f"{text!r}: give a comma-separated subset of {', '.join(allowed)}"
            )
        return names

    return parse


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.throughput", __doc__)
    ap.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="the SB3 algorithm")
    ap.add_argument(
        "--steps", type=positive_int, default=4096, help="env steps timed per condition"
    )
    ap.add_argument(
        "--vec-env",
        type=_choices("subproc", "dummy"),
        default=argparse.SUPPRESS,
        help="comma-separated vec-env kinds (default: subproc,dummy)",
    )
    ap.add_argument(
        "--feedback",
        type=_choices(*FEEDBACKS),
        default=argparse.SUPPRESS,
        help="comma-separated conditions (default: all three)",
    )
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config keys")
    args = ap.parse_args(argv)
    args.vec_env = getattr(args, "vec_env", ["subproc", "dummy"])
    args.feedback = getattr(args, "feedback", list(FEEDBACKS))
    try:
        cfgs = {k: load_config(args.algo, [*args.overrides, f"vec_env={k}"]) for k in args.vec_env}
    except USER_ERRORS as e:
        fail(ap, e)
    results: dict[tuple[str, str], float] = {}
    cells = [(kind, fb) for kind in args.vec_env for fb in args.feedback]
    with tqdm(cells, desc="throughput", unit="cell") as bar:
        for kind, fb in bar:
            cfg = cfgs[kind]
            results[(kind, fb)] = measure(cfg, fb, args.steps)
            bar.write(f"{kind:8s} {fb:10s} {results[(kind, fb)]:8.0f} frames/s")
    print(f"\n{args.algo.upper()}, {cfg.n_envs} envs, {args.steps} steps per cell (frames/s)\n")
    print("| vec env | " + " | ".join(args.feedback) + " |")
    print("|---|" + "---|" * len(args.feedback))
    for kind in args.vec_env:
        row = " | ".join(f"{results[(kind, fb)]:.0f}" for fb in args.feedback)
        print(f"| {kind} | {row} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
