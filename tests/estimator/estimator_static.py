"""Analytic static cases: a fixed-pose kinematics and one-shot estimator runs."""

from __future__ import annotations

import numpy as np
from estimator_biped import CORNERS

from estimator import (
    ContactForceEstimator,
    EstimatorConfig,
    FootKinematics,
    RobotDescription,
    Sample,
)

MASS = 100.0
G = 9.81


class FixedKinematics:
    """Kinematics protocol with feet at given poses relative to the CoM (world axes),
    whatever the joint angles (one dummy joint)."""

    n_joints = 1

    def __init__(self, feet_pos_rel_com, feet_rot=None) -> None:
        self.out = FootKinematics()
        self.out.feet_pos_rel_com[:] = feet_pos_rel_com
        if feet_rot is not None:
            self.out.feet_rot[:] = feet_rot

    def forward(self, imu_quat, joint_pos):
        return self.out


def static_robot(feet_pos_rel_com, feet_rot=None, mu=0.8, points=CORNERS) -> RobotDescription:
    return RobotDescription(
        mass=MASS, contact_points=points, friction=mu,
        kinematics=FixedKinematics(feet_pos_rel_com, feet_rot),
    )  # fmt: skip


def static_sample(contact, acc_world=(0.0, 0.0, 0.0)) -> Sample:
    """Level IMU (identity orientation) measuring ``acc_world - g``."""
    acc = np.asarray(acc_world, dtype=float) + np.array([0.0, 0.0, G])
    return Sample(accelerometer=acc, gyro=np.zeros(3), joint_pos=np.zeros(1),
                  contact=np.asarray(contact), dt_s=1e-3,
                  orientation=np.array([1.0, 0, 0, 0]))  # fmt: skip


def run_static(feet_pos_rel_com, contact, acc_world=(0, 0, 0), feet_rot=None, mu=0.8,
               **overrides):  # fmt: skip
    """One update of an estimator (paper preset + ``overrides``, known orientation)."""
    overrides.setdefault("orientation_source", "known")
    preset = overrides.pop("preset", "paper")
    robot = static_robot(feet_pos_rel_com, feet_rot, mu)
    est = ContactForceEstimator(robot, EstimatorConfig.preset(preset, **overrides))
    return est.update(static_sample(contact, acc_world))
