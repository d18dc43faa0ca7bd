"""The RL arms on video: controller (b) and a design's final policies on one pushed walk.

`write_rl_media` renders the first test episode controller (b) falls in (part 1's
committed outcomes, `docs/results/feedback/test_episodes.json`), the walk where
the residual has something to add, from half a second before the push to the
preset's GIF length after it: (b) beside every seed's final policy of a design,
side by side (`training.video.write_side_by_side`, 160 x 120 px tiles, real time).
"""

from __future__ import annotations

import json
from pathlib import Path

from training.rl_report import PART1_EPISODES, arm_name


def first_b_fall(episodes: Path = PART1_EPISODES) -> int:
    """The first test seed controller (b) fell in (part 1's committed run)."""
    doc = json.loads(Path(episodes).read_text())
    fell = doc["arms"]["imu-ankle"]["fell"]
    for seed, f in zip(doc["seeds"], fell, strict=True):
        if f:
            return int(seed)
    raise ValueError(f"controller (b) never fell in {episodes}")


def write_rl_media(
    out: Path, runs: list[str], design: str, folder: Path, seed: int | None = None
) -> list[dict]:
    """Write ``folder/media/<arm>.gif`` for the runs (``<feedback>-s<seed>`` in ``out``);
    returns one record per tile (arm, run seed, test seed, fell, file).

    Args:
        out: a grid's folder (`training.tools.rl_grid`).
        runs: its finished runs, all of one feedback condition.
        design: the runs' design (names the arm, `training.rl_report.arm_name`).
        folder: the feedback report's folder (the GIF goes into its ``media/``).
        seed: the test episode (None: `first_b_fall`).
    """
    from training.config import load_saved_config
    from training.envs import make_env
    from training.experiment import PRESETS, run_episode
    from training.residual import base_controller
    from training.rl_checkpoint import load_policy
    from training.video import write_side_by_side

    seed = first_b_fall() if seed is None else int(seed)
    size = {"render_mode": "rgb_array", "width": 160, "height": 120}
    cfg, extra = load_saved_config(out / "runs" / runs[0] / "config.yml")
    feedbacks = {load_saved_config(out / "runs" / r / "config.yml")[1]["feedback"] for r in runs}
    if len(feedbacks) != 1:
        raise ValueError(f"runs of one feedback condition only, got {sorted(feedbacks)}")
    arm = arm_name(feedbacks.pop(), design)
    file = f"media/{arm}.gif"
    pushes = cfg.eval.pushes_per_episode

    def episode(env, ctrl) -> tuple[dict, list]:
        _, info = env.reset(seed=seed)
        start = info["pushes"][0][0] if info["pushes"] else 1.0
        window = (max(0.0, start - 0.5), start + PRESETS["full"].gif_seconds)
        frames: list = []
        rec = run_episode(env, ctrl, seed, frames, window)
        env.close()
        return rec, frames

    base = extra["base_params"]
    env = make_env("none", cfg.task, pushes_per_episode=pushes, **size)
    rec, frames = episode(env, base_controller(env, {"kp": base["kp"], "kd_s": base["kd_s"]}))
    tiles = [("imu-ankle" + (" (fell)" if rec["fell"] else ""), frames)]
    written = [{"arm": "imu-ankle", "seed": seed, "fell": rec["fell"], "file": file}]
    for run in runs:
        factory, rcfg, rextra = load_policy(out / "runs" / run)
        env = make_env(rextra["feedback"], rcfg.task, pushes_per_episode=pushes, **size)
        rec, frames = episode(env, factory(env))
        label = f"{arm} s{rextra['seed']}" + (" (fell)" if rec["fell"] else "")
        tiles.append((label, frames))
        written.append(
            {
                "arm": arm,
                "run_seed": rextra["seed"],
                "seed": seed,
                "fell": rec["fell"],
                "file": file,
            }  # fmt: skip
        )
    write_side_by_side(tiles, folder / file)
    return written
