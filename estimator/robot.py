"""Robot description: mass, contact points, friction, gravity and kinematics.

The estimator needs, for each sample, the position of each foot-frame origin relative to
the centre of mass (CoM) and each foot's rotation, both in world axes, given the base
orientation and the joint angles. :class:`MujocoKinematics` provides them from any
MuJoCo model with a free-floating base; other kinematics implementations only need to
follow the :class:`Kinematics` protocol.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from .errors import ConfigError, ShapeError
from .geometry import convex_hull
from .views import RebindsViews


@dataclass
class FootKinematics:
    """Output of :meth:`Kinematics.forward` (arrays are overwritten by the next call).

    Attributes:
        feet_pos_rel_com: (2,3) [m] foot-frame origins minus the CoM, world axes,
            rows [right, left].
        feet_rot: (2,3,3) rotations world <- foot frame, [right, left].
        com_rel_imu: (3,) [m] CoM minus the IMU position, world axes.
        root_rot: (3,3) rotation world <- root (floating-base) body.
    """

    feet_pos_rel_com: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    feet_rot: np.ndarray = field(default_factory=lambda: np.tile(np.eye(3), (2, 1, 1)))
    com_rel_imu: np.ndarray = field(default_factory=lambda: np.zeros(3))
    root_rot: np.ndarray = field(default_factory=lambda: np.eye(3))


class Kinematics(Protocol):
    """What the estimator needs from a kinematic model."""

    n_joints: int

    def forward(self, imu_quat: np.ndarray, joint_pos: np.ndarray) -> FootKinematics:
        """Foot poses and CoM for IMU orientation ``imu_quat`` (4,) wxyz world <- IMU
        frame and joint angles ``joint_pos`` (n_joints,) [rad]."""
        ...


class MujocoKinematics(RebindsViews):
    """Forward kinematics of a floating-base MuJoCo model, with its own ``MjData``.

    The free joint is placed at the world origin (only relative positions are used),
    its orientation derived from the IMU site's; ``mj_kinematics`` and ``mj_comPos``
    then give the site frames and the CoM of the subtree of the free-joint body.

    Args:
        model: the robot model (not modified).
        root_joint: name of the free joint.
        joint_names: the actuated joints, in the order of ``Sample.joint_pos``.
        imu_site: site whose frame is the IMU frame; must be on the free-joint body.
        foot_sites: (right, left) sites whose frames are the foot frames (origin at the
            ankle axis projected onto the sole, x toward the toe, z up).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        root_joint: str,
        joint_names: Sequence[str],
        imu_site: str,
        foot_sites: Sequence[str],
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.root_joint = root_joint
        self.joint_names = tuple(joint_names)
        self.imu_site = imu_site
        self.foot_sites = tuple(foot_sites)
        if len(self.foot_sites) != 2:
            raise ConfigError(f"foot_sites needs (right, left), got {self.foot_sites}")
        jid = _id(model, mujoco.mjtObj.mjOBJ_JOINT, root_joint, "joint")
        if int(model.jnt_type[jid]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise ConfigError(f"joint {root_joint!r} is not a free joint")
        self.root_body = int(model.jnt_bodyid[jid])
        self.root_qposadr = int(model.jnt_qposadr[jid])
        self.root_dofadr = int(model.jnt_dofadr[jid])
        self.joint_qposadr = np.empty(len(self.joint_names), dtype=int)
        self.joint_dofadr = np.empty(len(self.joint_names), dtype=int)
        for k, name in enumerate(self.joint_names):
            j = _id(model, mujoco.mjtObj.mjOBJ_JOINT, name, "joint")
            if int(model.jnt_type[j]) not in _ONE_DOF:
                raise ConfigError(f"joint {name!r} is not a hinge or slide joint")
            self.joint_qposadr[k] = model.jnt_qposadr[j]
            self.joint_dofadr[k] = model.jnt_dofadr[j]
        self.n_joints = len(self.joint_names)
        self.imu_site_id = _id(model, mujoco.mjtObj.mjOBJ_SITE, imu_site, "site")
        if int(model.site_bodyid[self.imu_site_id]) != self.root_body:
            raise ConfigError(f"IMU site {imu_site!r} must be on the free-joint body")
        self.foot_site_ids = np.array(
            [_id(model, mujoco.mjtObj.mjOBJ_SITE, s, "site") for s in self.foot_sites]
        )
        # IMU site pose in the root body frame (constant: same rigid body).
        self.imu_pos_in_root = np.array(model.site_pos[self.imu_site_id], dtype=float)
        self.imu_quat_in_root = np.array(model.site_quat[self.imu_site_id], dtype=float)
        self._root_from_imu_conj = np.empty(4)
        mujoco.mju_negQuat(self._root_from_imu_conj, self.imu_quat_in_root)
        self.total_mass = float(model.body_subtreemass[self.root_body])
        self._root_quat = np.empty(4)
        self._out = FootKinematics()
        # Joints not listed stay at qpos0; the free joint sits at the world origin.
        self.data.qpos[:] = model.qpos0
        a = self.root_qposadr
        self.data.qpos[a : a + 3] = 0.0
        self._bind_views()

    _VIEWS = (
        "_qpos_root_quat", "_qpos_joints", "_site_xpos", "_site_xmat", "_xmat", "_com",
        "_feet_rot9", "_root_rot9",
    )  # fmt: skip

    def _bind_views(self) -> None:
        """Views into ``self.data`` and ``self._out``, written or read in place."""
        a = self.root_qposadr
        self._qpos_root_quat = self.data.qpos[a + 3 : a + 7]
        adr = self.joint_qposadr
        contiguous = len(adr) > 0 and np.array_equal(adr, np.arange(adr[0], adr[0] + len(adr)))
        if contiguous:  # write into a view of the joints' qpos block
            self._qpos_joints = self.data.qpos[int(adr[0]) : int(adr[0]) + len(adr)]
            self._joint_index = slice(None)
        else:
            self._qpos_joints, self._joint_index = self.data.qpos, adr
        # MjData attribute access builds a new array each time: keep views once
        self._site_xpos, self._site_xmat = self.data.site_xpos, self.data.site_xmat
        self._xmat = self.data.xmat
        self._com = self.data.subtree_com[self.root_body]
        self._feet_rot9 = self._out.feet_rot.reshape(2, 9)
        r, l = (int(i) for i in self.foot_site_ids)
        # a slice (a view, no copy) when the right and left sites are adjacent
        self._feet_index = slice(r, r + 2) if l == r + 1 else self.foot_site_ids
        self._root_rot9 = self._out.root_rot.reshape(9)

    def root_quat(self, imu_quat: np.ndarray) -> np.ndarray:
        """Quaternion (4,) wxyz world <- root body from the IMU's world <- IMU quaternion."""
        mujoco.mju_mulQuat(self._root_quat, imu_quat, self._root_from_imu_conj)
        return self._root_quat

    def forward(self, imu_quat: np.ndarray, joint_pos: np.ndarray) -> FootKinematics:
        """Foot poses relative to the CoM (world axes) for one sample.

        Args:
            imu_quat: (4,) unit quaternion wxyz, world <- IMU site frame.
            joint_pos: (n_joints,) [rad] (or [m] for slide joints).

        Returns:
            :class:`FootKinematics` (a reused object: copy what you keep).
        """
        out = self._out
        mujoco.mju_mulQuat(self._qpos_root_quat, imu_quat, self._root_from_imu_conj)
        self._qpos_joints[self._joint_index] = joint_pos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        com = self._com
        np.subtract(self._site_xpos[self._feet_index], com, out=out.feet_pos_rel_com)
        self._feet_rot9[:] = self._site_xmat[self._feet_index]
        np.subtract(com, self._site_xpos[self.imu_site_id], out=out.com_rel_imu)
        self._root_rot9[:] = self._xmat[self.root_body]
        return out


_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def _id(model: mujoco.MjModel, objtype: mujoco.mjtObj, name: str, what: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise ConfigError(f"model has no {what} named {name!r}")
    return int(i)


@dataclass
class RobotDescription:
    """What the estimator knows about the robot.

    Attributes:
        mass: total mass [kg].
        contact_points: (2, n, 2) [m] contact points (x, y) of [right, left] foot in its
            foot frame (the sole plane is z = 0); the same n for both feet.
        friction: Coulomb friction coefficient (dimensionless).
        gravity: (3,) [m/s^2] in world axes, default (0, 0, -9.81).
        kinematics: a :class:`Kinematics` object (e.g. :class:`MujocoKinematics`).
    """

    mass: float
    contact_points: np.ndarray
    friction: float
    kinematics: Kinematics
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))

    def __post_init__(self) -> None:
        pts = np.asarray(self.contact_points, dtype=float)
        if pts.ndim == 2:
            pts = np.stack([pts, pts])
        if pts.ndim != 3 or pts.shape[0] != 2 or pts.shape[2] != 2:
            raise ShapeError("contact_points", ("n", 2), np.shape(self.contact_points))
        for foot in pts:
            convex_hull(foot)  # raises ConfigError if degenerate
        self.contact_points = pts
        self.gravity = np.asarray(self.gravity, dtype=float)
        if self.gravity.shape != (3,):
            raise ShapeError("gravity", (3,), self.gravity.shape)
        if not self.mass > 0:
            raise ConfigError(f"mass must be > 0 kg, got {self.mass}")
        if not self.friction > 0:
            raise ConfigError(f"friction must be > 0, got {self.friction}")

    @property
    def n_corners(self) -> int:
        """Number of contact points per foot."""
        return int(self.contact_points.shape[1])

    @classmethod
    def from_mujoco(
        cls,
        model: mujoco.MjModel,
        *,
        root_joint: str,
        joint_names: Sequence[str],
        imu_site: str,
        foot_sites: Sequence[str],
        contact_points_in_foot: np.ndarray,
        friction: float,
    ) -> RobotDescription:
        """Description from a MuJoCo model; mass (subtree of the free-joint body) and
        gravity (``model.opt.gravity``) are read from the model.

        Args:
            contact_points_in_foot: (n,2) for both feet, or (2,n,2) [right, left], [m].
            Others: see :class:`MujocoKinematics`.
        """
        kin = MujocoKinematics(
            model,
            root_joint=root_joint,
            joint_names=joint_names,
            imu_site=imu_site,
            foot_sites=foot_sites,
        )
        return cls(
            mass=kin.total_mass,
            contact_points=np.asarray(contact_points_in_foot, dtype=float),
            friction=float(friction),
            kinematics=kin,
            gravity=np.array(model.opt.gravity, dtype=float),
        )
