"""The training task (every feedback condition, the evaluation's shadow estimator,
the Monitor-wrapped env the vector envs build) forks bit-identically."""

from __future__ import annotations

import dataclasses

import pytest
from env_copies import array_aliases, fork_and_compare

from training.config import TaskConfig
from training.envs import env_factory, make_env

# a push inside the compared window, IMU gravity (the Mahony filter's state is copied too)
TASK = dataclasses.replace(
    TaskConfig(),
    pushes_per_episode=1,
    push_window_s=(1.3, 1.45),
    push_force_range_n=(150.0, 200.0),
    gravity_source="imu",
)
WARMUP, STEPS = 125, 30

CASES = {
    "none": lambda: make_env("none", TASK),
    "sensed": lambda: make_env("sensed", TASK),
    "estimated": lambda: make_env("estimated", TASK),
    "none+shadow-estimator": lambda: make_env("none", TASK, shadow_estimator=True),
    "estimated+monitor": env_factory("estimated", TASK),
}


@pytest.mark.slow
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("name", list(CASES))
def test_task_env_forks_bit_identically(name, how):
    env = CASES[name]()
    other, first_diff, compared = fork_and_compare(env, how, WARMUP, STEPS)
    assert first_diff is None, f"{name}: the {how}d copy differs from step {first_diff}"
    assert compared == STEPS
    assert array_aliases(other) == array_aliases(env)
