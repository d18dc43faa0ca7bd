"""Reward and termination of `SuralpWalk-v0`: functions of one step's state.

Both read the same `StepState` (the last substep's trunk and CoM, the step's
mean mechanical power), so neither depends on the other having run first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from suralp_env.constants import N_JOINTS
from suralp_env.physics import tilt_from_quat

REWARD_TERMS = ("forward_velocity", "alive", "upright", "action_rate", "energy")
"""Reward terms, in the order they are summed; each is in ``info["reward_<term>"]``."""


class StepState(NamedTuple):
    """What the reward and the termination read at the end of an env step.

    Attributes:
        com_vel_x: whole-robot CoM velocity along world x, m/s.
        trunk_height: trunk origin height, m.
        tilt: angle between the trunk's z axis and the world's, rad.
        mean_power: mean over the step's substeps of |sum_j tau_j qdot_j|, W
            (true actuator torques and joint speeds).
    """

    com_vel_x: float
    trunk_height: float
    tilt: float
    mean_power: float


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see `reward_terms`) and the velocity kernel width."""

    forward_velocity: float = 1.0
    alive: float = 1.0
    upright: float = 1.0
    action_rate: float = 0.1
    energy: float = 1e-4
    velocity_tolerance_mps: float = 0.25


def reward_terms(
    weights: RewardWeights,
    state: StepState,
    target_speed_mps: float,
    action: np.ndarray,
    prev_action: np.ndarray,
) -> dict[str, float]:
    """The reward terms of a step, in `REWARD_TERMS` order (their sum is the reward).

    forward_velocity: w exp(-((v_x - target) / tolerance)^2); alive: w;
    upright: -w tilt^2; action_rate: -w |a - a_prev|^2 / 12 (actions (12,) in
    [-1, 1]); energy: -w mean power [W].
    """
    w = weights
    v_err = state.com_vel_x - target_speed_mps
    da = action - prev_action
    return {
        "forward_velocity": w.forward_velocity
        * math.exp(-((v_err / w.velocity_tolerance_mps) ** 2)),
        "alive": w.alive,
        "upright": -w.upright * state.tilt**2,
        "action_rate": -w.action_rate * float(np.dot(da, da)) / N_JOINTS,
        "energy": -w.energy * state.mean_power,
    }


def step_state(
    truth: dict[str, np.ndarray], joint_effort: np.ndarray, joint_vel: np.ndarray
) -> StepState:
    """The `StepState` of a step from its truth (`SuralpPhysics.truth`) and the true
    joint torques (n, 12) N m and speeds (n, 12) rad/s of its substeps."""
    power = np.abs(np.einsum("ij,ij->i", joint_effort, joint_vel))
    return StepState(
        com_vel_x=truth["com_vel"][-1, 0],
        trunk_height=truth["base_pos"][-1, 2],
        tilt=float(tilt_from_quat(truth["base_quat"][-1])),
        # sum / count is how ndarray.mean computes it, without its Python overhead
        mean_power=float(power.sum() / power.shape[0]),
    )


def is_fallen(state: StepState, min_trunk_height_m: float, max_tilt_rad: float) -> bool:
    """A fall: the trunk below ``min_trunk_height_m`` or tilted beyond ``max_tilt_rad``."""
    return bool(state.trunk_height < min_trunk_height_m or state.tilt > max_tilt_rad)
