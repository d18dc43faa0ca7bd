"""Names of every model element, in one place (resolved to ids once, in `physics.py`).

Order conventions (README and ``docs/env.md``): the right leg comes before the left
one everywhere; corners are numbered 1..4 per foot as in the paper's Table I
(1 heel-left, 2 toe-left, 3 heel-right, 4 toe-right, in the foot's own frame).
"""

from __future__ import annotations

SIDES: tuple[str, str] = ("right", "left")
"""Foot order used by every array with a per-foot axis: index 0 right, 1 left."""

LEG_JOINTS: tuple[str, ...] = (
    "hip_yaw",
    "hip_roll",
    "hip_pitch",
    "knee",
    "ankle_pitch",
    "ankle_roll",
)
"""Joints of one leg, from the trunk to the foot."""

JOINT_NAMES: tuple[str, ...] = tuple(f"{side}_{j}" for side in SIDES for j in LEG_JOINTS)
"""The 12 actuated joints: right leg (6) then left leg (6). Actuators share these names."""
N_JOINTS = len(JOINT_NAMES)
"""Actuated joints (12): the length of actions, joint readings and servo targets."""

ROOT_JOINT = "root"
FLOOR_GEOM = "floor"
TRUNK_BODY = "trunk"
IMU_SITE = "imu"
TRACKING_CAMERA = "track"

LEG_BODIES: tuple[str, ...] = (
    "hip_yaw_link",
    "hip_roll_link",
    "thigh",
    "shank",
    "ankle_link",
    "foot",
)
"""Bodies of one leg (prefixed by the side), one per joint in `LEG_JOINTS`."""


def foot_body(side: str) -> str:
    """Name of the foot body of ``side`` ("right" or "left")."""
    return f"{side}_foot"


def sole_site(side: str) -> str:
    """Site at the foot-frame origin: the ankle axis projected onto the sole plane."""
    return f"{side}_sole"


def corner_name(side: str, k: int) -> str:
    """Geom and site name of contact point ``k`` (1-based) of foot ``side``."""
    return f"{side}_corner{k}"


# Sensor names (all MuJoCo sensors; their values are in `MjData.sensordata`).
ACCEL_SENSOR = "accelerometer"
GYRO_SENSOR = "gyro"
TRUNK_POS_SENSOR = "trunk_pos"
TRUNK_QUAT_SENSOR = "trunk_quat"
TRUNK_LINVEL_SENSOR = "trunk_linvel"
TRUNK_ANGVEL_SENSOR = "trunk_angvel"
COM_POS_SENSOR = "com_pos"
COM_VEL_SENSOR = "com_vel"


def joint_pos_sensor(joint: str) -> str:
    return f"{joint}_pos"


def joint_vel_sensor(joint: str) -> str:
    return f"{joint}_vel"


def joint_effort_sensor(joint: str) -> str:
    return f"{joint}_effort"


def touch_sensor(side: str, k: int) -> str:
    return f"{side}_corner{k}_touch"


def sole_pos_sensor(side: str) -> str:
    return f"{side}_sole_pos"


def sole_quat_sensor(side: str) -> str:
    return f"{side}_sole_quat"


def sole_axis_sensor(side: str, axis: str) -> str:
    """Sensor of the sole frame's ``axis`` ("x", "y" or "z") in world coordinates."""
    return f"{side}_sole_{axis}axis"


def foot_contact_sensor(side: str) -> str:
    """Contact sensor giving the net ground wrench on foot ``side``."""
    return f"{side}_foot_contact"
