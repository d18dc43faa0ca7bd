"""A policy's episode as a GIF or MP4, from ``gymnasium.make(..., render_mode="rgb_array")``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from training.config import TaskConfig
from training.envs import TEST_SEED, make_env
from training.evaluation import run_episode
from training.policy import Policy


def record_video(
    policy: Policy,
    feedback: str,
    task: TaskConfig,
    path: str | Path,
    *,
    seed: int = TEST_SEED,
    max_steps: int | None = None,
    width: int = 320,
    height: int = 240,
    pushes_per_episode: int | None = None,
    frame_every: int = 4,
    progress: bool = False,
) -> dict[str, float]:
    """Roll out one deterministic episode with ``render_mode="rgb_array"``, write ``path``.

    Every ``frame_every``-th control step is a frame (4: 25 fps at 100 Hz control);
    ``progress`` shows a bar of control steps (stderr).

    Returns the episode's row (`training.evaluation.EPISODE_KEYS`).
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
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=task.max_episode_steps, desc="episode", unit="step", leave=False)
    try:
        row = run_episode(
            env,
            policy,
            seed,
            frames=frames,
            frame_every=frame_every,
            on_step=None if bar is None else bar.update,
        )
    finally:
        env.close()
        if bar is not None:
            bar.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fps = 1.0 / (frame_every * env.unwrapped.dt)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps)
    return row


def write_side_by_side(
    tiles: list[tuple[str, list[np.ndarray]]], path: str | Path, frame_ms: float = 80.0
) -> None:
    """One GIF of several episodes side by side, each labelled; an episode that ended
    early holds its last frame.

    Args:
        tiles: (label, frames) per episode; frames (H, W, 3) uint8, the same H and W.
        path: the GIF to write.
        frame_ms: display time of a frame [ms] (80: real time at one frame per 8
            control steps of 10 ms).
    """
    import imageio.v2 as imageio
    from PIL import Image, ImageDraw

    if not tiles or any(not f for _, f in tiles):
        raise ValueError("every tile needs at least one frame")
    width = tiles[0][1][0].shape[1]
    strip = []
    for i in range(max(len(f) for _, f in tiles)):
        row = np.concatenate([f[min(i, len(f) - 1)] for _, f in tiles], axis=1)
        img = Image.fromarray(row)
        draw = ImageDraw.Draw(img)
        for k, (label, _) in enumerate(tiles):
            draw.text((4 + width * k, 2), label, fill=(255, 255, 255))
        strip.append(np.asarray(img))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, strip, duration=frame_ms, loop=0)
