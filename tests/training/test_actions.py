"""The footstep + ankle task wrapper."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from training.config import TaskConfig
from training.envs import make_env

CALM = dataclasses.replace(
    TaskConfig(),
    pushes_per_episode=0,
    payload_mass_range_kg=None,
    friction_range=None,
    sensor_noise="ideal",
    max_episode_steps=120,
)


@pytest.fixture(scope="module")
def env():
    e = make_env("none", CALM)
    yield e
    e.close()


def test_zero_action_is_the_scripted_walker(env):
    env.reset(seed=0)
    for _ in range(100):
        _, _, term, _, info = env.step(np.zeros(4))
        assert not term
        assert info["truth"]["com_pos"][-1, 2] > 0.6
    # zero action sends zero residual: the joint targets are the walker's
    inner = env.unwrapped
    assert np.allclose(inner._prev_action, 0.0)


def test_reward_terms_sum_to_reward(env):
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, 4))
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert set(k[7:] for k in info if k.startswith("reward_")) == {
            "alive",
            "com",
            "upright",
            "action",
            "fall",
        }
        assert reward == pytest.approx(sum(terms))


def test_footstep_action_moves_the_swing_foot(env):
    env.reset(seed=0)
    task = env
    inner = env.unwrapped
    k = int(np.flatnonzero(task._swing_foot == 0)[0]) + 300  # mid right swing
    task._filtered[:] = [1.0, 0.0, 0.0, 0.0]
    task._held[:] = 0.0
    task._was_swing = 0
    delta = task.joint_offsets(k)
    assert np.abs(delta[:6]).max() > 0.01  # the right (swing) leg moves
    assert np.abs(delta[6:10]).max() < 1e-9  # the left hip/knee stay on the plan
    assert np.abs(delta).max() < inner.action_scale_rad


def test_observation_layout_and_bad_action(env):
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (46 - 12 + 3 + 12 + 3 + 4,)
    assert np.linalg.norm(obs[34:37]) == pytest.approx(1.0, abs=1e-5)  # gravity direction
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(12))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0]))


@pytest.mark.parametrize("feedback", ["estimated", "sensed"])
def test_force_conditions_differ_only_by_the_force_features(env, feedback):
    other = make_env(feedback, CALM)
    try:
        a, _ = env.reset(seed=5)
        b, _ = other.reset(seed=5)
        assert b.shape[0] == a.shape[0] + 12
        for _ in range(5):
            a, ra, *_ = env.step(np.full(4, 0.3))
            b, rb, *_ = other.step(np.full(4, 0.3))
        assert ra == pytest.approx(rb)
        assert np.allclose(a[:34], b[:34])  # IMU, encoders, clock, planned contact
        assert np.allclose(a[34:], b[46:])  # the task's features after the 12 forces
    finally:
        other.close()


@pytest.mark.slow
def test_imu_gravity_follows_the_true_trunk_tilt():
    """gravity_source="imu": the Mahony filter on the noisy 1 kHz IMU samples tracks
    the simulated trunk's gravity direction through a pushed walk."""
    task = dataclasses.replace(TaskConfig(), gravity_source="imu", pushes_per_episode=1)
    env = make_env("none", task)
    truth_env = make_env("none", dataclasses.replace(task, gravity_source="truth"))
    g = slice(34, 37)  # after the 34 base values (layout test above)
    try:
        obs, _ = env.reset(seed=3)
        ref, _ = truth_env.reset(seed=3)
        errors = []
        pushed, done = False, False
        while not done:
            zero = np.zeros(4, dtype=np.float32)
            obs, _, term, trunc, info = env.step(zero)
            ref, *_ = truth_env.step(zero)
            pushed |= bool(np.any(info["truth"]["push_force"] != 0))
            done = term or trunc
            assert np.linalg.norm(obs[g]) == pytest.approx(1.0, abs=1e-6)
            errors.append(np.degrees(np.arccos(np.clip(obs[g] @ ref[g], -1, 1))))
        # same seed, same physics: only the observed gravity differs
        assert np.array_equal(np.delete(obs, np.s_[34:37]), np.delete(ref, np.s_[34:37]))
        assert pushed
        assert 0 < np.max(errors) < 3.0 and np.mean(errors) < 1.0  # degrees
    finally:
        env.close()
        truth_env.close()


def test_unknown_gravity_source_is_refused():
    with pytest.raises(ValueError, match="gravity_source"):
        make_env("none", dataclasses.replace(TaskConfig(), gravity_source="magic"))
