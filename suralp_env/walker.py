"""The scripted walking controller: joint targets that make the model follow a `WalkPlan`.

The pelvis (trunk origin) is placed so that the *full* model's CoM, heavy swinging
legs included, sits on the planned LIPM CoM: a fixed-point iteration on the
trunk position, each pass solving both legs' IK and the model's forward
kinematics. The trunk is kept upright with no yaw. The whole reference is
computed once per (robot, gait) pair at the simulation rate and cached.

Servo command: the actuators are MuJoCo position servos, tau = kp (u - q) - kv qdot.
Joint-velocity feedforward rides on the target: u = q_ref + (kv / kp) qdot_ref gives
tau = kp (q_ref - q) + kv (qdot_ref - qdot).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from suralp_env.gait import GaitParams, WalkPlan, make_plan
from suralp_env.kinematics import leg_ik
from suralp_env.model import RobotParams, build_model


@dataclass(frozen=True)
class Reference:
    """Joint-space reference of a planned walk, one row per simulation sample.

    Attributes:
        plan: the walking plan it follows.
        q: (n, 12) joint targets, rad, `constants.JOINT_NAMES` order.
        qd: (n, 12) joint-velocity targets, rad/s.
        trunk_pos: (n, 3) trunk origin in world, m.
        com: (n, 3) CoM of the model at the reference pose, m (matches plan.com).
        servo_target: (n, 12) actuator commands u = q + (kv / kp) qd, rad.
    """

    plan: WalkPlan
    q: np.ndarray
    qd: np.ndarray
    trunk_pos: np.ndarray
    com: np.ndarray
    servo_target: np.ndarray

    def initial_qpos(self) -> np.ndarray:
        """(19,) MuJoCo qpos at t = 0: trunk pose then the 12 joints."""
        qpos = np.zeros(7 + 12)
        qpos[:3] = self.trunk_pos[0]
        qpos[3] = 1.0
        qpos[7:] = self.q[0]
        return qpos


def hip_offsets(rp: RobotParams) -> np.ndarray:
    """(2, 3) hip joint centres [right, left] in the trunk frame, m."""
    return np.array(
        [
            [0.0, -rp.hip_offset_y_m, -rp.hip_offset_z_m],
            [0.0, rp.hip_offset_y_m, -rp.hip_offset_z_m],
        ]
    )


def _joint_targets(rp: RobotParams, trunk_pos: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """(n, 12) IK solution for trunk positions (n, 3) and sole positions (n, 2, 3)."""
    hips = hip_offsets(rp)
    q = np.zeros((len(trunk_pos), 12))
    for i in range(2):
        ankle = feet[:, i] + np.array([0.0, 0.0, rp.sole_to_ankle_m])
        q[:, 6 * i : 6 * i + 6] = leg_ik(
            trunk_pos + hips[i], ankle, None, None, rp.upper_leg_m, rp.lower_leg_m
        )
    return q


def _com_offsets(model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """(n, 3) CoM minus trunk origin for joint angles q (n, 12), trunk upright."""
    data = mujoco.MjData(model)
    mass = model.body_mass[1:]
    total = mass.sum()
    out = np.empty((len(q), 3))
    data.qpos[:7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    for k in range(len(q)):
        data.qpos[7:] = q[k]
        mujoco.mj_kinematics(model, data)
        out[k] = mass @ data.xipos[1:] / total
    return out


@functools.lru_cache(maxsize=8)
def make_reference(
    robot: RobotParams | None = None, gait: GaitParams | None = None, iterations: int = 3
) -> Reference:
    """Joint reference that walks ``gait`` on the model of ``robot`` (cached)."""
    rp = robot or RobotParams()
    gp = gait or GaitParams(dt_s=rp.timestep_s)
    if abs(gp.dt_s - rp.timestep_s) > 1e-12:
        raise ValueError(f"gait dt_s {gp.dt_s} must equal the model timestep {rp.timestep_s}")
    plan = make_plan(gp)
    model = build_model(rp)
    # Subsample the CoM-offset computation (it varies slowly) and interpolate.
    stride = 5
    idx = np.arange(0, len(plan), stride)
    if idx[-1] != len(plan) - 1:
        idx = np.r_[idx, len(plan) - 1]
    trunk = plan.com.copy()
    trunk[:, 2] = plan.com[:, 2]
    offset = np.zeros((len(plan), 3))
    for _ in range(iterations):
        trunk = plan.com - offset
        q = _joint_targets(rp, trunk[idx], plan.foot_pos[idx])
        off_sub = _com_offsets(model, q)
        offset = np.stack(
            [np.interp(plan.t_s, plan.t_s[idx], off_sub[:, j]) for j in range(3)], axis=1
        )
    trunk = plan.com - offset
    q = _joint_targets(rp, trunk, plan.foot_pos)
    qd = np.gradient(q, gp.dt_s, axis=0)
    com = trunk + offset
    servo = q + (rp.kv / rp.kp) * qd
    for arr in (q, qd, trunk, com, servo):
        arr.setflags(write=False)
    return Reference(plan, q, qd, trunk, com, servo)


_SETTLED: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def settled_state(model: mujoco.MjModel, reference) -> tuple[np.ndarray, np.ndarray]:
    """Initial (qpos, qvel): the t = 0 pose after 0.5 s of holding it on the floor.

    Placed at zero penetration the robot would start by sinking into its soft
    contacts; starting from the settled state makes t = 0 a true standstill.
    Cached per (robot, gait) pair; the settling time does not count as episode time.
    """
    key = (reference.plan.params, model.nq, float(model.body_mass.sum()))
    if key not in _SETTLED:
        data = mujoco.MjData(model)
        data.qpos[:] = reference.initial_qpos()
        data.ctrl[:] = reference.servo_target[0]
        for _ in range(int(round(0.5 / model.opt.timestep))):
            mujoco.mj_step(model, data)
        _SETTLED[key] = (data.qpos.copy(), data.qvel.copy())
    return _SETTLED[key]
