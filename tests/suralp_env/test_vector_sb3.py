"""`suralp_env.vector.sb3.SharedMemoryVecEnv`: SB3's VecEnv API, the same results as
`DummyVecEnv` bit for bit; the estimated env (compiled estimator core) in workers."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from vector_compare import action_stream, assert_identical

import suralp_env  # noqa: F401
from suralp_env.vector import make_vec
from suralp_env.vector.sb3 import SharedMemoryVecEnv


def _walk():
    env = gym.make("SuralpWalk-v0", action_mode="absolute", max_episode_steps=30)
    return Monitor(env, info_keywords=("fell",))


def _drop_wall_clock(infos):
    for info in infos:  # Monitor's episode summary carries its wall-clock time "t"
        info.get("episode", {}).pop("t", None)


@pytest.mark.slow
def test_matches_dummy_vec_env_through_resets():
    """3 envs, 200 steps with falls and time limits: observations, float32 rewards, dones,
    infos (terminal_observation, TimeLimit.truncated, Monitor's episode) and reset_infos
    bit for bit, seeds used once at the next reset."""
    a = SharedMemoryVecEnv([_walk] * 3, workers=1, context="fork")
    b = DummyVecEnv([_walk] * 3)
    try:
        a.seed(7)
        b.seed(7)
        assert_identical(a.reset(), b.reset(), "reset")
        assert_identical(a.reset_infos, b.reset_infos, "reset infos")
        dones = 0
        for t, act in enumerate(action_stream(3, 200)):
            ra, rb = a.step(act), b.step(act)
            _drop_wall_clock(ra[3])
            _drop_wall_clock(rb[3])
            assert_identical(ra, rb, f"step {t}")
            assert_identical(a.reset_infos, b.reset_infos, f"reset infos {t}")
            dones += int(ra[2].sum())
        assert dones >= 10 and ra[1].dtype == np.float32
        assert_identical(a.reset(), b.reset(), "unseeded reset")  # seeds were used once
    finally:
        a.close()
        b.close()


def test_vec_env_attribute_api():
    a = SharedMemoryVecEnv([_walk] * 3, workers=1, context="fork")
    try:
        a.reset()
        assert a.env_is_wrapped(Monitor) == [True] * 3
        assert a.env_is_wrapped(gym.wrappers.RecordVideo, indices=[2]) == [False]
        assert a.get_attr("time_s") == [0.0] * 3
        a.set_attr("tag", "x", indices=[1, 2])
        assert a.get_attr("tag", indices=[1, 2]) == ["x", "x"]
        assert a.has_attr("tag") is False  # env 0 has none
        assert a.env_method("get_episode_rewards", indices=2) == [[]]
        assert a.render_mode is None and a.num_envs == 3
    finally:
        a.close()


@pytest.mark.slow
def test_estimated_env_runs_its_compiled_core_in_workers():
    """The estimated env, its workers started by forkserver (the default): observations
    (estimated forces included) and infos (accuracy) as SyncVectorEnv's; the estimator,
    compiled core and all, pickles back from a worker."""
    eid = "wrappers:SuralpWalkEstimatedForces-v0"
    a = make_vec(eid, 2, max_episode_steps=30)
    b = gym.vector.SyncVectorEnv([functools.partial(gym.make, eid, max_episode_steps=30)] * 2)
    try:
        assert_identical(a.reset(seed=11), b.reset(seed=11))
        zero = np.zeros((2, 12), np.float32)
        for t in range(35):  # through one time limit
            assert_identical(a.step(zero), b.step(zero), f"step {t}")
        estimator = a.get_attr("estimator")[1]
        assert type(estimator.core).__name__ == "CompiledCore"
    finally:
        a.close()
        b.close()
