"""The feedback experiment's shared pieces: its seeds, arms, presets, task and one episode.

What `training.tools.feedback_experiment` (the experiment: selection, test,
chunks, report) and any other experiment on the same task import: the
selection and test seeds (`SELECT_SEED`, `TEST_SEED`), the arms (`ARMS`: a
`training.controllers` controller under a feedback condition), the run sizes
(`PRESETS`), the task (`task_config`: the training task, IMU attitude on), an
arm's env and controller (`make_arm_env`), one seeded episode's record
(`run_episode`) and the commit a result was made with (`git_commit`).
"""

from __future__ import annotations

import dataclasses
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from training.config import TaskConfig
from training.controllers import CONTROLLERS

SELECT_SEED = 1_000_000
"""First selection seed."""
TEST_SEED = 2_000_000
"""First test seed (disjoint from selection and from training's 1000 s + i)."""


@dataclass(frozen=True)
class Arm:
    """One arm: a controller under one feedback condition."""

    name: str
    controller: str
    feedback: str  # training feedback condition: none / sensed / estimated
    estimator: str | None = None  # estimator preset of the estimated condition
    label: str = "none"  # summary.json "feedback"


ARMS = (
    Arm("walker", "walker", "none"),
    Arm("imu-ankle", "imu-ankle", "none"),
    Arm("cop-sensed", "cop-feedback", "sensed", label="sensed"),
    Arm(
        "cop-estimated-effort-aware",
        "cop-feedback",
        "estimated",
        "effort-aware",
        "estimated-effort-aware",
    ),
    Arm("cop-estimated-paper", "cop-feedback", "estimated", "paper", "estimated-paper"),
)
ARM = {a.name: a for a in ARMS}


@dataclass(frozen=True)
class Preset:
    """Sizes of one run."""

    select_episodes: int
    test_episodes: int
    chunk: int
    imu_grid: tuple[dict[str, float], ...]
    kz_grid: tuple[float, ...]
    task_overrides: tuple[tuple[str, Any], ...] = ()
    gif_seconds: float = 3.0


def _imu_grid(att, kp, kd) -> tuple[dict[str, float], ...]:
    return tuple({"attitude_kp": a, "kp": p, "kd_s": d} for a in att for p in kp for d in kd)


PRESETS = {
    "full": Preset(
        select_episodes=60,
        test_episodes=600,
        chunk=20,
        # rate leads up to 0.4 s: 0.2 s was the best of a first grid that ended there
        imu_grid=_imu_grid((0.02, 0.1), (0.5, 1.0, 2.0), (0.05, 0.1, 0.2, 0.3, 0.4)),
        kz_grid=(-1.0, -0.5, -0.25, -0.1, 0.1),
    ),
    # a smoke run of every stage (tests): short episodes with an early push
    "quick": Preset(
        select_episodes=2,
        test_episodes=3,
        chunk=2,
        imu_grid=_imu_grid((0.1,), (1.0,), (0.0, 0.1)),
        kz_grid=(-0.25, 0.1),
        task_overrides=(("max_episode_steps", 80), ("push_window_s", (0.2, 0.4))),
        gif_seconds=0.5,
    ),
}


def task_config(preset: Preset, attitude_kp: float = 0.1) -> TaskConfig:
    """The experiment's task: the training task's defaults, IMU attitude on."""
    task = dataclasses.replace(TaskConfig(), gravity_source="imu", attitude_kp=attitude_kp)
    return dataclasses.replace(task, **dict(preset.task_overrides))


def _split_params(params: dict[str, float]) -> tuple[float, dict[str, float]]:
    ctrl = dict(params)
    return float(ctrl.pop("attitude_kp", 0.1)), ctrl


def make_arm_env(arm: Arm, preset: Preset, params: dict[str, float], **kw):
    """(env, controller) of an arm with its parameters."""
    from training.envs import make_env

    att, ctrl = _split_params(params)
    task = task_config(preset, att)
    if arm.estimator is not None:
        task = dataclasses.replace(task, estimator_config=arm.estimator)
    env = make_env(arm.feedback, task, **kw)
    controller = CONTROLLERS[arm.controller](env, **ctrl)
    return env, controller


def run_episode(env, controller, seed: int, frames: list | None = None, window=None) -> dict:
    """One episode; its record (seed, fell, steps, fall time, the push, estimator RMSE)."""
    obs, info = env.reset(seed=seed)
    controller.reset()
    inner = env.unwrapped
    (push,) = info["pushes"] or [(float("nan"), (0.0, 0.0, 0.0), 0.0)]
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(controller(obs))
        steps += 1
        if frames is not None and window[0] <= inner.time_s <= window[1] and steps % 8 == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    fell = bool(info.get("fell")) or bool(info.get("diverged"))
    return {
        "seed": seed,
        "fell": fell,
        "steps": steps,
        "fall_time_s": inner.time_s if fell else None,
        "push_start_s": push[0],
        "push_force_n": list(push[1]),
        "est_corner_rmse_pct_mg": _finite(info.get("est_corner_rmse_pct_mg")),
    }


def _finite(x) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def git_commit() -> str:
    """HEAD of the checkout this module runs from ("unknown" outside git)."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
