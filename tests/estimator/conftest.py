"""Fixtures: the small test biped of ``estimator_biped.py`` and its description."""

from __future__ import annotations

import mujoco
import pytest
from estimator_biped import CORNERS, JOINTS, load_model

from estimator import RobotDescription


@pytest.fixture(scope="session")
def biped_model() -> mujoco.MjModel:
    return load_model()


@pytest.fixture(scope="session")
def biped_robot(biped_model) -> RobotDescription:
    return RobotDescription.from_mujoco(
        biped_model, root_joint="root", joint_names=JOINTS, imu_site="imu",
        foot_sites=("right_sole", "left_sole"), contact_points_in_foot=CORNERS, friction=0.8,
    )  # fmt: skip


@pytest.fixture(scope="session")
def noisy_push_walk():
    """A 3 s scripted walk with realistic sensor noise and 150-250 N trunk pushes."""
    from suralp_env.rollout import record_walk
    from suralp_env.sensors import SensorNoise

    # the env's push shorthand (record_walk's own ``pushes`` takes explicit pushes)
    return record_walk(
        seed=3, max_episode_steps=300, sensor_noise=SensorNoise.realistic(),
        push_force_range_n=(150.0, 250.0), push_duration_s=0.1, push_interval_s=(0.8, 1.2),
    )  # fmt: skip
