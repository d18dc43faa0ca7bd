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
