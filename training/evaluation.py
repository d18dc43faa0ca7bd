"""Deterministic evaluation of policies on seeded test episodes.

Each episode is scored by its return, whether it fell (or diverged), the forward
distance of the CoM, the RMS error of the CoM's forward velocity against the
plan's, and, through the estimator running beside the rollout (in the
``estimated`` condition it is the one the policy sees; otherwise a shadow copy
whose output is not observed), the estimator's accuracy under that policy
(`wrappers.ACCURACY_KEYS`). The command line is `training.tools.evaluate`.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from suralp_env import substeps
from training.config import TaskConfig
from training.envs import TEST_SEED, make_env
from training.policy import Policy

EPISODE_KEYS = (
    "return",
    "steps",
    "fell",
    "distance_m",
    "velocity_rmse_mps",
    "est_corner_rmse_n",
    "est_corner_rmse_pct_mg",
    "est_cop_rmse_ss_mm",
    "est_corner_rmse_quiet_n",
)
"""Keys of each episode row returned by `evaluate_policy_episodes`."""


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int,
    frames: list | None = None,
    frame_every: int = 2,
    on_step: Callable[[], object] | None = None,
) -> dict[str, float]:
    """One deterministic episode; its row of `EPISODE_KEYS` (NaN where not measured).

    ``frames`` (if given) receives every ``frame_every``-th rendered frame;
    ``on_step`` is called after every control step (a progress bar's update).
    """
    inner = env.unwrapped
    planned_speed = np.gradient(inner.plan.com[:, 0], inner.robot.timestep_s)
    obs, _ = env.reset(seed=seed)
    total, steps, x0, x1 = 0.0, 0, None, None
    sq_vel, info = [], {}
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        if on_step is not None:
            on_step()
        if frames is not None and steps % frame_every == 0:
            frames.append(env.render())
        truth = substeps(env).get("truth")  # at any info level; None after a diverged step
        if truth is not None:
            com = truth["com_pos"]
            x0 = com[0, 0] if x0 is None else x0
            x1 = com[-1, 0]
            k = inner.plan.index(inner.time_s)
            sq_vel.append((truth["com_vel"][-1, 0] - planned_speed[k]) ** 2)
        if terminated or truncated:
            break
    row = {
        "return": total,
        "steps": float(steps),
        "fell": float(bool(info.get("fell")) or bool(info.get("diverged"))),
        "distance_m": float("nan") if x0 is None else float(x1 - x0),
        "velocity_rmse_mps": float(np.sqrt(np.mean(sq_vel))) if sq_vel else float("nan"),
    }
    for key in (k for k in EPISODE_KEYS if k.startswith("est_")):  # from ACCURACY_KEYS
        row[key] = float(info.get(key, float("nan")))
    return row


def evaluate_policy_episodes(
    policy: Policy,
    feedback: str,
    task: TaskConfig,
    episodes: int,
    seed0: int = TEST_SEED,
    *,
    shadow_estimator: bool = True,
    pushes_per_episode: int | None = None,
    progress: bool = False,
) -> list[dict[str, float]]:
    """Rows of `EPISODE_KEYS` for episodes seeded ``seed0 .. seed0 + episodes - 1``.

    ``pushes_per_episode`` overrides the task's (the config's ``eval.pushes_per_episode``
    is what selection and test use); ``progress`` shows a bar of episodes (stderr).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = make_env(
        feedback, task, shadow_estimator=shadow_estimator, pushes_per_episode=pushes_per_episode
    )
    try:
        seeds = range(seed0, seed0 + episodes)
        if progress:
            from tqdm.auto import tqdm

            seeds = tqdm(seeds, desc=f"{feedback} test episodes", unit="ep", leave=False)
        return [run_episode(env, policy, seed) for seed in seeds]
    finally:
        env.close()


def summarize(rows: list[dict[str, float]]) -> dict[str, float]:
    """Mean of every key over episodes (NaN-aware; fall rate as a share)."""
    out = {}
    for key in EPISODE_KEYS:
        vals = np.array([r[key] for r in rows], dtype=float)
        out[key] = float(np.mean(vals[np.isfinite(vals)])) if np.isfinite(vals).any() else np.nan
    return out
