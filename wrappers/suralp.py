"""The SURALP-to-estimator adapter: how the estimator describes the SURALP model.

One place for what the estimator is told about SURALP: the free joint, the
twelve leg joints in the env's order, the IMU site, the sole frames and the
four corner points of each sole (the paper's Table I, `RobotParams`). The
estimated-force wrapper and every tool that runs the estimator on a SURALP walk
build their `RobotDescription` here.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import mujoco
import numpy as np

from estimator import RobotDescription
from suralp_env import constants as C

__all__ = ["suralp_robot", "suralp_robot_description"]


def suralp_robot(env) -> RobotDescription:
    """The estimator's description of the SURALP model of ``env`` (unwrapped)."""
    return RobotDescription.from_mujoco(
        env.model,
        root_joint=C.ROOT_JOINT,
        joint_names=C.JOINT_NAMES,
        imu_site=C.IMU_SITE,
        foot_sites=tuple(C.sole_site(s) for s in C.SIDES),
        contact_points_in_foot=np.asarray(env.robot.contact_points_in_foot),
        friction=env.robot.friction,
    )


def suralp_robot_description(
    env: gym.Env,
    *,
    mass_kg: float | None = None,
    friction: float | None = None,
    payload_kg: float = 0.0,
) -> RobotDescription:
    """The estimator's description of a SuralpWalk env's robot: its nominal model.

    Built on a copy of the env's MuJoCo model with the trunk at its nominal mass
    (whatever payload the env drew this episode), so the description stays what a
    real robot's estimator has: the model it was given, not the simulator's state.

    Args:
        env: a SuralpWalk env (possibly wrapped).
        mass_kg: total mass the estimator assumes [kg] (None: nominal, 114 kg); the
            difference from nominal goes on the trunk, where the env puts a payload,
            so the mass, the kinematics' CoM and the inverse dynamics agree.
        friction: friction coefficient the estimator assumes (None: ``RobotParams.friction``).
        payload_kg: a known payload on the trunk [kg], added after ``mass_kg``.

    Raises:
        ValueError: the trunk would have a mass <= 0, or friction <= 0.
    """
    inner = env.unwrapped
    model = copy.deepcopy(inner.model)
    trunk = inner.physics.trunk_body
    nominal_trunk = float(model.body_mass[trunk]) - inner.payload_kg
    nominal_total = float(model.body_subtreemass[trunk]) - inner.payload_kg
    extra = (0.0 if mass_kg is None else float(mass_kg) - nominal_total) + float(payload_kg)
    if not nominal_trunk + extra > 0:
        raise ValueError(
            f"estimator mass {mass_kg} kg with payload {payload_kg} kg leaves the trunk "
            f"{nominal_trunk + extra:.3g} kg"
        )
    model.body_mass[trunk] = nominal_trunk + extra
    mujoco.mj_setConst(model, mujoco.MjData(model))
    robot = suralp_robot(_ModelView(model, inner.robot))
    if friction is not None:
        if not friction > 0:
            raise ValueError(f"estimator friction must be > 0, got {friction}")
        robot.friction = float(friction)
    return robot


class _ModelView:
    """What `suralp_robot` reads from an env: a model and its params."""

    def __init__(self, model: mujoco.MjModel, robot) -> None:
        self.model, self.robot = model, robot
