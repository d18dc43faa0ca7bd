"""`WindowedPushes`: the push schedule of the task."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from training.config import TaskConfig
from training.envs import make_env
from training.pushes import WindowedPushes


def _env(n_pushes: int):
    task = dataclasses.replace(TaskConfig(), pushes_per_episode=n_pushes, max_episode_steps=50)
    env = make_env("none", task)
    wrapper = env
    while not isinstance(wrapper, WindowedPushes):
        wrapper = wrapper.env
    return env, wrapper


def test_one_push_per_window_and_seeded():
    env, wrapper = _env(3)
    env.reset(seed=4)
    first = [(t, f.copy()) for t, f in wrapper.schedule]
    assert len(first) == 3
    for (t, force), (a, b) in zip(first, [(1.0, 3.5), (3.5, 6.0), (6.0, 8.5)], strict=True):
        assert a - 0.01 <= t <= b + 0.01
        assert 250.0 <= np.linalg.norm(force) <= 500.0 and force[2] == 0.0
    env.reset(seed=4)
    assert all(
        t == t2 and np.array_equal(f, f2)
        for (t, f), (t2, f2) in zip(first, wrapper.schedule, strict=True)
    )
    t0, f0 = first[0]
    assert np.array_equal(wrapper.push_at(t0), f0)
    assert np.array_equal(wrapper.push_at(t0 + 0.1), np.zeros(3))
    env.close()


def test_push_reaches_the_trunk():
    env, wrapper = _env(1)
    env.reset(seed=0)
    t0, force = wrapper.schedule[0]
    wrapper.set_schedule([(0.0, force)])  # push now
    _, _, _, _, info = env.step(np.zeros(4))
    assert np.array_equal(info["push_force_n"], force)
    inner = env.unwrapped
    assert np.array_equal(inner.data.xfrc_applied[inner.physics.trunk_body, :3], force)
    # the env applies it through its own push path: the truth knows it
    assert np.array_equal(info["truth"]["push_force"][0], force)
    env.close()


def test_rejects_env_with_its_own_pushes():
    import gymnasium as gym

    import suralp_env  # noqa: F401

    with pytest.raises(ValueError, match="push_force_range_n=None"):
        WindowedPushes(gym.make("SuralpWalk-v0", push_force_range_n=(1, 2)), 1, (1, 2), (1, 2), 0.1)
