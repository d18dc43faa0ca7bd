"""Run a saved policy in ``gymnasium.make(..., render_mode="rgb_array")`` and save a video.

    python -m training.tools.play RUN_DIR [--video out/play.gif] [--seed N] [--steps N] [--final]

Loads ``best_model.zip`` and ``best_vecnormalize.pkl`` (``--final``: the end-of-
training ones) of a `training.tools.train` run folder, builds the run's task (with its
test push count, ``eval.pushes_per_episode``) and feedback condition with
``render_mode="rgb_array"`` (`training.video.record_video`),
acts deterministically, prints the episode's figures and writes every fourth
frame (25 fps) to the GIF or MP4 ``--video``.
"""

from __future__ import annotations

from suralp_env.cli import positive_int
from training.envs import TEST_SEED
from training.policy import load_run
from training.tools._cli import USER_ERRORS, fail, parser
from training.video import record_video


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.play", __doc__)
    ap.add_argument("run_dir", help="a training.tools.train run folder")
    ap.add_argument("--video", default="out/play.gif", help="output .gif or .mp4")
    ap.add_argument("--seed", type=int, default=TEST_SEED, help="episode seed")
    ap.add_argument(
        "--steps", type=int, default=None, help="cap the episode length, control steps (10 ms)"
    )
    ap.add_argument("--final", action="store_true", help="final model instead of the best")
    ap.add_argument("--width", type=positive_int, default=320, help="frame width, pixels")
    ap.add_argument("--height", type=positive_int, default=240, help="frame height, pixels")
    args = ap.parse_args(argv)
    if args.steps is not None and args.steps < 2:
        fail(ap, f"--steps must be >= 2, got {args.steps}")
    try:
        run = load_run(args.run_dir, "final" if args.final else "best")
    except USER_ERRORS as e:
        fail(ap, e)
    row = record_video(
        run.policy(),
        run.feedback,
        run.config.task,
        args.video,
        seed=args.seed,
        max_steps=args.steps,
        width=args.width,
        height=args.height,
        pushes_per_episode=run.config.eval.pushes_per_episode,
        progress=True,
    )
    print(
        f"{run.feedback} seed {args.seed}: return {row['return']:.1f}, steps {row['steps']:.0f}, "
        f"fell {bool(row['fell'])}, distance {row['distance_m']:.3f} m -> {args.video}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
