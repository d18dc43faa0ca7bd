"""The wrench the ground must supply, by floating-base inverse dynamics.

Removes the paper's massless-leg and ``H_dot = 0`` assumptions (its Note 1): with the
base orientation, the IMU's gyro and accelerometer, and the joint angles, velocities
and (filtered, differentiated) accelerations, ``mujoco.mj_inverse`` on a contact-free
copy of the model gives ``qfrc_inverse``; its six free-joint rows are the generalised
force the contacts must supply. MuJoCo's free joint has translational DoFs along the
world axes (force rows in world axes) and rotational DoFs in the body frame about the
body origin (moment rows in body axes, about the free-joint body's origin).

With the IMU on the free-joint body the base's angular velocity and origin
acceleration follow from the gyro and accelerometer in closed form (rigid lever arm).
With the IMU below joints (a torso above a waist) they come from the kinematics of
those joints: the base's angular velocity is the gyro's minus the joints' share
(``J_rot q_dot`` of the IMU site), and its linear acceleration is the one that makes
the IMU site's acceleration (``mj_rnePostConstraint`` + ``mj_objectAcceleration``,
with the joints' accelerations and the base's angular one) equal the accelerometer's.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from .robot import MujocoKinematics
from .views import RebindsViews


class LowPass:
    """First-order low-pass ``y += a (x - y)``, ``a = 1 - exp(-2 pi f_c dt)``."""

    def __init__(self, n: int, cutoff_hz: float) -> None:
        self.cutoff_hz = float(cutoff_hz)
        self.y = np.zeros(n)

    def update(self, x: np.ndarray, dt_s: float) -> np.ndarray:
        if self.cutoff_hz <= 0:
            self.y[:] = x
        else:
            a = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt_s)
            self.y += a * (x - self.y)
        return self.y


class InverseDynamicsWrench(RebindsViews):
    """Ground wrench from inverse dynamics on a contact-free copy of the robot model.

    Args:
        kinematics: the robot's :class:`MujocoKinematics` (its model is copied, with
            every constraint, contacts included, and its sensors disabled; its own
            ``MjData``).
        joint_acc_cutoff_hz: low-pass on the finite-differenced joint velocities [Hz].
        angular_acc_cutoff_hz: low-pass on the finite-differenced gyro [Hz].
    """

    def __init__(
        self,
        kinematics: MujocoKinematics,
        joint_acc_cutoff_hz: float = 40.0,
        angular_acc_cutoff_hz: float = 40.0,
    ) -> None:
        self.kin = kinematics
        self.model = copy.deepcopy(kinematics.model)
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        # mj_inverse also evaluates every sensor of the model (64 on SURALP, ~40% of
        # its time here); qfrc_inverse does not depend on them
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self.data = mujoco.MjData(self.model)
        n = kinematics.n_joints
        self._qdd = LowPass(n, joint_acc_cutoff_hz)
        self._alpha = LowPass(3, angular_acc_cutoff_hz)
        self._r_root_imu = np.empty(9)
        mujoco.mju_quat2Mat(self._r_root_imu, kinematics.imu_quat_in_root)
        self._r_root_imu = self._r_root_imu.reshape(3, 3)
        self._prev_q = np.zeros(n)
        self._prev_qd = np.zeros(n)
        self._prev_w = np.zeros(3)
        self._target = np.zeros(6)
        self._fresh = True
        d, kin = self.data, kinematics
        d.qpos[:] = kin.qpos_ref  # fixed joints at their values, the base at the origin
        self._bind_views()

    _VIEWS = ("_root_quat", "_qpos_joints", "_qvel", "_qacc", "_qfrc", "_com")

    def _bind_views(self) -> None:
        """Views into ``self.data``, written or read in place."""
        d, kin, n = self.data, self.kin, self.kin.n_joints
        a = kin.root_qposadr
        self._root_quat = d.qpos[a + 3 : a + 7]
        if isinstance(kin._joint_index, slice):
            lo = int(kin.joint_qposadr[0])
            self._qpos_joints = d.qpos[lo : lo + n]
        else:
            self._qpos_joints = d.qpos
        self._qvel, self._qacc = d.qvel, d.qacc  # zero except the entries set per call
        self._qfrc = d.qfrc_inverse
        self._com = d.subtree_com[kin.root_body]
        self._jacp, self._jacr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        self._acc6 = np.zeros(6)

    def reset(self) -> None:
        """Forget the differentiation history."""
        self._qdd.y[:] = 0.0
        self._alpha.y[:] = 0.0
        self._fresh = True

    def target(
        self,
        imu_quat: np.ndarray,
        imu_rot: np.ndarray,
        gyro: np.ndarray,
        accel: np.ndarray,
        joint_pos: np.ndarray,
        joint_vel: np.ndarray | None,
        dt_s: float,
        gravity: np.ndarray,
    ) -> np.ndarray:
        """The wrench d (6,) = [force (N, world), moment about the CoM (N*m, world)].

        Args:
            imu_quat: (4,) wxyz world <- IMU. imu_rot: (3,3) the same as a matrix.
            gyro: (3,) rad/s IMU frame. accel: (3,) m/s^2 specific force, IMU frame.
            joint_pos: (n,) rad. joint_vel: (n,) rad/s or None (then differentiated).
            dt_s: s. gravity: (3,) m/s^2 world.
        """
        kin, d = self.kin, self.data
        qd = (joint_pos - self._prev_q) / dt_s if joint_vel is None else joint_vel
        if self._fresh and joint_vel is None:
            qd = np.zeros_like(joint_pos)
        if kin.imu_on_root:
            w_body = self._r_root_imu @ gyro
        else:
            w_body = self._base_rate_below_joints(imu_quat, imu_rot, gyro, joint_pos, qd)
        if self._fresh:
            qdd, alpha = self._qdd.y, self._alpha.y
            self._fresh = False
        else:
            qdd = self._qdd.update((qd - self._prev_qd) / dt_s, dt_s)
            alpha = self._alpha.update((w_body - self._prev_w) / dt_s, dt_s)
        self._prev_q[:] = joint_pos
        self._prev_qd[:] = qd
        self._prev_w[:] = w_body
        if not kin.imu_on_root:
            return self._target_below_joints(imu_rot, accel, w_body, qd, qdd, alpha)

        v = kin.root_dofadr
        mujoco.mju_mulQuat(self._root_quat, imu_quat, kin._root_from_imu_conj)
        self._qpos_joints[kin._joint_index] = joint_pos
        qvel, qacc = self._qvel, self._qacc
        qvel[v + 3 : v + 6] = w_body
        qvel[kin.joint_dofadr] = qd
        r_root = imu_rot @ self._r_root_imu.T
        # base-origin acceleration from the IMU's: a_o = a_imu - alpha x r - w x (w x r)
        wx, wy, wz = (r_root @ w_body).tolist()
        ax, ay, az = (r_root @ alpha).tolist()
        rx, ry, rz = (r_root @ kin.imu_pos_in_root).tolist()  # IMU minus root origin
        ux, uy, uz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx  # w x r
        gx, gy, gz = (imu_rot @ accel + gravity).tolist()  # a_imu, world
        qacc[v] = gx - (ay * rz - az * ry) - (wy * uz - wz * uy)
        qacc[v + 1] = gy - (az * rx - ax * rz) - (wz * ux - wx * uz)
        qacc[v + 2] = gz - (ax * ry - ay * rx) - (wx * uy - wy * ux)
        qacc[v + 3 : v + 6] = alpha
        qacc[kin.joint_dofadr] = qdd
        mujoco.mj_inverse(self.model, d)
        # root origin at 0: subtree_com is the CoM minus the root origin
        return free_joint_wrench(self._qfrc[v : v + 6], r_root, self._com, out=self._target)

    def _base_rate_below_joints(self, imu_quat, imu_rot, gyro, joint_pos, qd) -> np.ndarray:
        """Base angular velocity (3,) rad/s, root axes, when joints separate the IMU from
        the base; leaves the pose of this sample in ``self.data`` (kinematics done)."""
        kin, m, d = self.kin, self.model, self.data
        self._root_quat[:] = kin.root_quat(imu_quat, joint_pos)
        self._qpos_joints[kin._joint_index] = joint_pos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, kin.imu_site_id)
        w_world = imu_rot @ gyro - self._jacr[:, kin.joint_dofadr] @ qd
        return d.xmat[kin.root_body].reshape(3, 3).T @ w_world

    def _target_below_joints(self, imu_rot, accel, w_body, qd, qdd, alpha) -> np.ndarray:
        """`target` for an IMU below joints (pose already set by `_base_rate_below_joints`)."""
        kin, m, d = self.kin, self.model, self.data
        v, jd = kin.root_dofadr, kin.joint_dofadr
        qvel, qacc = self._qvel, self._qacc
        qvel[v : v + 3] = 0.0
        qvel[v + 3 : v + 6] = w_body
        qvel[jd] = qd
        qacc[v : v + 3] = 0.0
        qacc[v + 3 : v + 6] = alpha
        qacc[jd] = qdd
        mujoco.mj_comVel(m, d)
        mujoco.mj_rnePostConstraint(m, d)  # cacc of every body, gravity included
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_SITE, kin.imu_site_id,
                                     self._acc6, 0)  # fmt: skip
        # the base's translational DoFs add their acceleration to every point
        qacc[v : v + 3] = imu_rot @ accel - self._acc6[3:]
        mujoco.mj_inverse(m, d)
        r_root = d.xmat[kin.root_body].reshape(3, 3)
        return free_joint_wrench(self._qfrc[v : v + 6], r_root, self._com, out=self._target)


def free_joint_wrench(
    qfrc_free: np.ndarray, root_rot: np.ndarray, com_rel_root: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """Wrench (6,) [force N world, moment N*m about the CoM, world axes] equivalent to the
    six free-joint entries of a generalised force.

    MuJoCo's free joint: DoFs 0-2 translate the body origin along the world axes (their
    generalised force is the force in world axes), DoFs 3-5 rotate about the body origin
    in the body frame (their generalised force is the moment about the body origin in
    body axes).

    Args:
        qfrc_free: (6,) free-joint rows of e.g. ``qfrc_inverse``.
        root_rot: (3,3) world <- free-joint body. com_rel_root: (3,) [m] CoM minus the
            body origin, world axes.
    """
    t = np.zeros(6) if out is None else out
    fx, fy, fz = qfrc_free[:3].tolist()
    mx, my, mz = (root_rot @ qfrc_free[3:6]).tolist()  # about the body origin, world
    cx, cy, cz = com_rel_root.tolist()
    t[0], t[1], t[2] = fx, fy, fz
    t[3] = mx - (cy * fz - cz * fy)
    t[4] = my - (cz * fx - cx * fz)
    t[5] = mz - (cx * fy - cy * fx)
    return t
