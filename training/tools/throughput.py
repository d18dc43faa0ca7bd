"""Training throughput (env frames/s) per feedback condition, in one run.

    python -m training.tools.throughput [--algo ppo|sac] [--steps 4096]
        [--vec-env subproc,dummy,shm]
        [--n-envs 1,2,4] [--feedback none,estimated,sensed] [key=value ...]

For each condition, vec-env kind and number of envs, builds the training setup of
``training/configs/<algo>.yml`` (same envs, `VecNormalize`, network; no evaluation
callback; ``n_envs`` overridden) and times ``model.learn(steps)``: env stepping,
policy inference and the gradient updates, after construction. Prints a Markdown
table of frames/s and the machine's load.
"""

from __future__ import annotations

import argparse
import os
import time

from tqdm.auto import tqdm

from suralp_env.cli import positive_int
from training.config import FEEDBACKS, TrainConfig, load_config
from training.envs import VEC_ENVS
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


def _counts(text: str) -> list[int]:
    """An argparse type: a comma-separated list of positive ints."""
    try:
        counts = [int(t) for t in text.split(",") if t]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give comma-separated ints >= 1, e.g. 1,2,4")
    return counts


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.throughput", __doc__)
    ap.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="the SB3 algorithm")
    ap.add_argument(
        "--steps", type=positive_int, default=4096, help="env steps timed per condition"
    )
    ap.add_argument(
        "--vec-env",
        type=_choices(*VEC_ENVS),
        default=argparse.SUPPRESS,
        help="comma-separated vec-env kinds (default: subproc,dummy,shm; auto also works)",
    )
    ap.add_argument(
        "--n-envs",
        type=_counts,
        default=[1, 2, 4],
        help="comma-separated numbers of training envs",
    )
    ap.add_argument(
        "--feedback",
        type=_choices(*FEEDBACKS),
        default=argparse.SUPPRESS,
        help="comma-separated conditions (default: all three)",
    )
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config keys")
    args = ap.parse_args(argv)
    args.vec_env = getattr(args, "vec_env", ["subproc", "dummy", "shm"])
    args.feedback = getattr(args, "feedback", list(FEEDBACKS))
    try:
        cfgs = {
            (k, n): load_config(args.algo, [*args.overrides, f"vec_env={k}", f"n_envs={n}"])
            for k in args.vec_env
            for n in args.n_envs
        }
    except USER_ERRORS as e:
        fail(ap, e)
    results: dict[tuple[str, int, str], float] = {}
    cells = [(kind, n, fb) for (kind, n) in cfgs for fb in args.feedback]
    with tqdm(cells, desc="throughput", unit="cell") as bar:
        for kind, n, fb in bar:
            results[(kind, n, fb)] = fps = measure(cfgs[(kind, n)], fb, args.steps)
            bar.write(f"{kind:8s} {n} envs {fb:10s} {fps:8.0f} frames/s")
    print(
        f"\n{args.algo.upper()}, {args.steps} steps per cell (frames/s), "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f} at the end\n"
    )
    print("| vec env | envs | " + " | ".join(args.feedback) + " |")
    print("|---|---|" + "---|" * len(args.feedback))
    for kind, n in cfgs:
        row = " | ".join(f"{results[(kind, n, fb)]:.0f}" for fb in args.feedback)
        print(f"| {kind} | {n} | {row} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
