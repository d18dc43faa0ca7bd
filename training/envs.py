"""Env factories: the same task for every feedback condition, only the observation differs.

``make_env(feedback, task)`` builds ``wrappers:<FEEDBACK_IDS[feedback]>`` with the
task's pushes, payload, friction and sensor noise, then `FootstepAnkleTask` on
top (and `training.hip.TrunkTiltTask` above it when ``task.trunk_tilt_scale_rad`` > 0).
With ``shadow_estimator=True`` (evaluation only) the conditions that do not observe
the estimate still run the estimator beside the rollout, so its accuracy under every
learned policy is measured; their observation is unchanged.

Seeds: training env ``i`` of training seed ``s`` starts from ``1000 * s + i``;
selection (EvalCallback) and test episodes use their own, far-apart seeds.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import suralp_env
import wrappers
from training.actions import RESIDUAL_SCALE_RAD, FootstepAnkleTask
from training.config import FEEDBACKS, TaskConfig

TEST_SEED = 2_000_000
"""First seed of the final (test) evaluation episodes, apart from training and selection."""


def env_id(feedback: str) -> str:
    """The ``"wrappers:<id>"`` env id of a feedback condition (works in subprocesses)."""
    if feedback not in FEEDBACKS:
        raise ValueError(f"feedback must be one of {FEEDBACKS}, got {feedback!r}")
    return f"wrappers:{wrappers.FEEDBACK_IDS[feedback]}"


def push_distribution(task: TaskConfig, pushes_per_episode: int | None = None):
    """The task's `suralp_env.PushDistribution`: ``pushes_per_episode`` (default the
    task's) pushes, one in each equal part of ``task.push_window_s``."""
    n = task.pushes_per_episode if pushes_per_episode is None else pushes_per_episode
    return suralp_env.PushDistribution(
        force_range_n=task.push_force_range_n,
        duration_s=task.push_duration_s,
        count=n,
        window_s=task.push_window_s,
    )


def env_kwargs(feedback: str, task: TaskConfig, pushes_per_episode: int | None = None) -> dict:
    """`gymnasium.make` keyword arguments of the task (identical across conditions)."""
    kw = {
        # the task's wrapper (`FootstepAnkleTask`) reads the 1 kHz arrays from info;
        # `env_factory` drops them again before they cross a vector env's pipe
        "info_level": "substeps",
        "action_mode": "residual",
        "action_scale_rad": RESIDUAL_SCALE_RAD,
        "pushes": push_distribution(task, pushes_per_episode),
        "payload_mass_range_kg": task.payload_mass_range_kg,
        "friction_range": task.friction_range,
        "sensor_noise": (
            suralp_env.SensorNoise.realistic()
            if task.sensor_noise == "realistic"
            else suralp_env.SensorNoise()
        ),
        "max_episode_steps": task.max_episode_steps,
    }
    if feedback == "estimated":
        kw["estimator_config"] = task.estimator_config
    return kw


class _DropTail(gym.ObservationWrapper):
    """Removes the last ``n`` observation values (the shadow estimator's features)."""

    def __init__(self, env: gym.Env, n: int) -> None:
        super().__init__(env)
        box = env.observation_space
        self.n = n
        self.observation_space = spaces.Box(box.low[:-n], box.high[:-n], dtype=box.dtype)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return observation[: -self.n]


def make_env(
    feedback: str,
    task: TaskConfig,
    *,
    render_mode: str | None = None,
    shadow_estimator: bool = False,
    pushes_per_episode: int | None = None,
    width: int = 640,
    height: int = 480,
) -> gym.Env:
    """One env of the task under feedback condition ``feedback`` (see the module doc).

    ``pushes_per_episode`` overrides the task's (evaluation uses single-push episodes).
    """
    kw = env_kwargs(feedback, task, pushes_per_episode)
    if render_mode is not None:
        kw.update(render_mode=render_mode, width=width, height=height)
    env = gym.make(env_id(feedback), **kw)
    if shadow_estimator and feedback != "estimated":
        est = wrappers.EstimatedForceObservation(env, task.estimator_config)
        env = _DropTail(wrappers.EstimationAccuracy(est), 2 * est.n_corners + 4)
    env = FootstepAnkleTask(
        env,
        footstep_scale_m=task.footstep_scale_m,
        ankle_scale_rad=task.ankle_scale_rad,
        action_filter_alpha=task.action_filter_alpha,
        com_tolerance_m=task.com_tolerance_m,
        com_weight=task.com_weight,
        upright_weight=task.upright_weight,
        action_weight=task.action_weight,
        fall_penalty=task.fall_penalty,
        gravity_source=task.gravity_source,
        attitude_kp=task.attitude_kp,
    )
    if task.trunk_tilt_scale_rad > 0:
        from training.hip import TrunkTiltTask

        env = TrunkTiltTask(
            env,
            tilt_scale_rad=task.trunk_tilt_scale_rad,
            tilt_filter_alpha=task.action_filter_alpha,
        )
    return env


def env_factory(
    feedback: str,
    task: TaskConfig,
    monitor_dir: str | None = None,
    rank: int = 0,
    pushes_per_episode: int | None = None,
) -> Callable[[], gym.Env]:
    """A picklable thunk for `SubprocVecEnv` / `DummyVecEnv`: `make_env`, its per-substep
    info keys dropped (`suralp_env.StepLevelInfo`), then `Monitor`."""

    def _thunk() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        env = suralp_env.StepLevelInfo(
            make_env(feedback, task, pushes_per_episode=pushes_per_episode)
        )
        path = None if monitor_dir is None else f"{monitor_dir}/{rank}"
        keys = wrappers.ACCURACY_KEYS if feedback == "estimated" else ()
        return Monitor(env, path, info_keywords=("fell", *keys))

    return _thunk


VEC_ENVS = ("subproc", "dummy", "shm", "auto")
"""Values of ``vec_env`` (`training.config.TrainConfig`)."""

AUTO_CANDIDATES = ("dummy", "shm")
"""What ``vec_env="auto"`` chooses from: the two with identical results (so the
pick, which depends on the machine and its load, never changes what is learnt)."""


def make_vec_env(
    feedback: str,
    task: TaskConfig,
    n_envs: int,
    seed: int,
    vec_env: str = "subproc",
    monitor_dir: str | None = None,
):
    """``n_envs`` copies in a vec env of kind ``vec_env`` (`VEC_ENVS`), env ``i`` seeded
    ``seed + i``.

    ``"shm"`` is `suralp_env.vector.sb3.SharedMemoryVecEnv` (shared memory, env 0
    stepped in this process, one process per core; bit-identical to ``"dummy"``).
    ``"auto"`` times ``"dummy"`` and ``"shm"`` here (`pick_vec_env`) and takes the
    faster: with 2 or more envs and a free core for each process ``"shm"``, on an
    oversubscribed machine (or with one env) ``"dummy"``; figures: ``docs/env.md``,
    section "Vector envs", and ``python -m training.tools.throughput``.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {vec_env!r}")
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if vec_env == "auto":
        vec_env, rates = pick_vec_env(feedback, task, n_envs)
        said = ", ".join(f"{k} {v:.0f}" for k, v in rates.items()) or "not measured (1 env)"
        print(f"make_vec_env: env steps/s measured here: {said}; using {vec_env}", flush=True)
    fns = [env_factory(feedback, task, monitor_dir, i) for i in range(n_envs)]
    if vec_env == "shm":
        from suralp_env.vector.sb3 import SharedMemoryVecEnv

        venv = SharedMemoryVecEnv(fns)
    else:
        venv = SubprocVecEnv(fns) if vec_env == "subproc" else DummyVecEnv(fns)
    venv.seed(seed)
    return venv


def pick_vec_env(
    feedback: str, task: TaskConfig, n_envs: int, steps: int = 50
) -> tuple[str, dict[str, float]]:
    """The faster of `AUTO_CANDIDATES` for ``n_envs`` envs of the condition, by timing
    ``steps`` zero-action vector steps of each here (after 5); and the rates measured
    (env steps/s). One env: "dummy", not measured (a second process has nothing to do)."""
    if n_envs == 1:
        return "dummy", {}
    rates = {}
    for kind in AUTO_CANDIDATES:
        venv = make_vec_env(feedback, task, n_envs, seed=0, vec_env=kind)
        try:
            venv.reset()
            zero = np.zeros((n_envs, *venv.action_space.shape), dtype=venv.action_space.dtype)
            for _ in range(5):
                venv.step(zero)
            t0 = time.perf_counter()
            for _ in range(steps):
                venv.step(zero)
            rates[kind] = n_envs * steps / (time.perf_counter() - t0)
        finally:
            venv.close()
    return max(rates, key=rates.get), rates
