"""SURALP biped walking in MuJoCo, with the raw sensors of a real robot.

Importing the package registers the Gymnasium id ``SuralpWalk-v0``.
"""

import os

# Headless rendering: EGL works on this kind of machine (OSMesa did not). Set
# before dm_control or mujoco pick a GL backend; a user's own choice wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register

from suralp_env.env import SuralpWalkEnv
from suralp_env.gait import GaitParams, Phase, WalkPlan, make_plan
from suralp_env.kinematics import leg_ik
from suralp_env.model import RobotParams, build_mjcf, build_model, export_xml
from suralp_env.observation import OBSERVATION_TABLE
from suralp_env.physics import tilt_from_quat
from suralp_env.pushes import Push, PushDistribution, PushSchedule
from suralp_env.sensors import EffortModel, SensorNoise
from suralp_env.stepinfo import INFO_LEVELS, StepLevelInfo, publish_substeps, substeps
from suralp_env.walker import hip_offsets

PAPER_WALK_STEPS = 1010
"""Env steps of the paper's 10.1 s walk at the default 100 Hz control rate."""

register(
    id="SuralpWalk-v0",
    entry_point="suralp_env.env:SuralpWalkEnv",
    max_episode_steps=PAPER_WALK_STEPS,
)

__all__ = [
    "OBSERVATION_TABLE",
    "GaitParams",
    "Phase",
    "Push",
    "PushDistribution",
    "PushSchedule",
    "RobotParams",
    "EffortModel",
    "INFO_LEVELS",
    "SensorNoise",
    "StepLevelInfo",
    "SuralpWalkEnv",
    "WalkPlan",
    "build_mjcf",
    "build_model",
    "export_xml",
    "hip_offsets",
    "leg_ik",
    "make_plan",
    "publish_substeps",
    "substeps",
    "tilt_from_quat",
]
