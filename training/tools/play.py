"""Run a saved policy in ``gymnasium.make(..., render_mode="rgb_array")`` and save a video.

    python -m training.play RUN_DIR --video out.gif [--seed N] [--steps N] [--final]

Loads ``best_model.zip`` and ``best_vecnormalize.pkl`` (``--final``: the end-of-
training ones) of a `training.train` run folder, builds the run's task (with its
test push count, ``eval.pushes_per_episode``) and feedback condition with
``render_mode="rgb_array"`` (`training.envs.make_env`),
acts deterministically, prints the episode's figures and writes every fourth
frame (25 fps) to the GIF or MP4 ``--video``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from training.envs import TEST_SEED, make_env
from training.evaluate import Policy, load_run, run_episode


def record_video(
    policy: Policy,
    feedback: str,
    task,
    path: str | Path,
    *,
    seed: int = TEST_SEED,
    max_steps: int | None = None,
    width: int = 320,
    height: int = 240,
    pushes_per_episode: int | None = None,
    frame_every: int = 4,
) -> dict[str, float]:
    """Roll out one deterministic episode with ``render_mode="rgb_array"``, write ``path``.

    Every ``frame_every``-th control step is a frame (4: 25 fps at 100 Hz control).

    Returns the episode's row (`training.evaluate.EPISODE_KEYS`).
    """
    import dataclasses

    import imageio.v2 as imageio

    if frame_every < 1:
        raise ValueError(f"frame_every must be >= 1, got {frame_every}")
    if max_steps is not None:
        if max_steps < 2:
            raise ValueError(f"max_steps must be >= 2, got {max_steps}")
        task = dataclasses.replace(task, max_episode_steps=max_steps)
    env = make_env(
        feedback,
        task,
        render_mode="rgb_array",
        width=width,
        height=height,
        pushes_per_episode=pushes_per_episode,
    )
    frames: list[np.ndarray] = []
    try:
        row = run_episode(env, policy, seed, frames=frames, frame_every=frame_every)
    finally:
        env.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fps = 1.0 / (frame_every * env.unwrapped.dt)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m training.play",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("run_dir", help="a training.train run folder")
    ap.add_argument("--video", default="play.gif", help="output .gif or .mp4")
    ap.add_argument("--seed", type=int, default=TEST_SEED, help="episode seed")
    ap.add_argument("--steps", type=int, default=None, help="cap the episode length")
    ap.add_argument("--final", action="store_true", help="final model instead of the best")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    args = ap.parse_args(argv)
    run = load_run(args.run_dir, "final" if args.final else "best")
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
    )
    print(
        f"{run.feedback} seed {args.seed}: return {row['return']:.1f}, steps {row['steps']:.0f}, "
        f"fell {bool(row['fell'])}, distance {row['distance_m']:.3f} m -> {args.video}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
