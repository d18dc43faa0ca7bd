"""Deterministic test episodes of a saved policy, or of the scripted walker alone.

    python -m training.tools.evaluate RUN_DIR [--episodes 20] [--pushes 1] [--final]
    python -m training.tools.evaluate --zero [--feedback none] [--episodes 30] [--pushes 1]

Prints the mean of every figure of `training.evaluation.EPISODE_KEYS` over the
seeded test episodes (``--zero``: the scripted walker alone, zero action;
``--pushes``: pushes per episode, default the run config's
``eval.pushes_per_episode``; ``--no-estimator``: skip the shadow estimator).
"""

from __future__ import annotations

from suralp_env.cli import positive_int
from training.config import FEEDBACKS, load_config
from training.envs import TEST_SEED
from training.evaluation import evaluate_policy_episodes, summarize
from training.policy import load_run, zero_policy
from training.tools._cli import USER_ERRORS, fail, parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.evaluate", __doc__)
    ap.add_argument("run_dir", nargs="?", default=None, help="a training.tools.train run folder")
    ap.add_argument("--zero", action="store_true", help="zero action (the scripted walker)")
    ap.add_argument("--feedback", choices=FEEDBACKS, default="none", help="with --zero")
    ap.add_argument("--episodes", type=positive_int, default=20, help="test episodes")
    ap.add_argument("--seed", type=int, default=TEST_SEED, help="first episode seed")
    ap.add_argument(
        "--pushes", type=int, default=None, help="pushes per episode (default: the run's config)"
    )
    ap.add_argument("--final", action="store_true", help="final model instead of the best")
    ap.add_argument("--no-estimator", action="store_true", help="no shadow estimator")
    args = ap.parse_args(argv)
    if (args.run_dir is None) == (not args.zero):
        fail(ap, "give a RUN_DIR or --zero (not both)")
    if args.pushes is not None and args.pushes < 0:
        fail(ap, f"--pushes must be >= 0, got {args.pushes}")
    try:
        if args.zero:
            cfg, policy, feedback = load_config("ppo"), zero_policy, args.feedback
        else:
            run = load_run(args.run_dir, "final" if args.final else "best")
            cfg, policy, feedback = run.config, run.policy(), run.feedback
    except USER_ERRORS as e:
        fail(ap, e)
    pushes = cfg.eval.pushes_per_episode if args.pushes is None else args.pushes
    rows = evaluate_policy_episodes(
        policy,
        feedback,
        cfg.task,
        args.episodes,
        args.seed,
        shadow_estimator=not args.no_estimator,
        pushes_per_episode=pushes,
        progress=True,
    )
    who = "zero action" if args.zero else str(args.run_dir)
    print(f"{who}, {feedback}, {args.episodes} episodes from seed {args.seed}, {pushes} push(es)")
    for key, value in summarize(rows).items():
        print(f"  {key:24s} {value:.4g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
