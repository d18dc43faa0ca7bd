"""Forward kinematics of a floating-base MuJoCo model for the estimator.

`MujocoKinematics` gives, per sample, each foot frame's origin relative to the centre
of mass (CoM) and its rotation, both in world axes, from the IMU orientation and the
encoders. It works on any humanoid: the free joint may be unnamed (found), the IMU may
sit on any body (its pose relative to the floating base comes from the kinematics of
the joints in between, a waist for instance), a foot frame is a site or a body plus an
offset, and every model joint is either estimated (in ``joint_names``, the order of
``Sample.joint_pos``) or fixed at a given value; joints that are neither are held at
``qpos0`` with an `EstimatorWarning`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .chains import ONE_DOF, chain_joints, element_id, find_free_joint, joint_nq, name_of
from .errors import ConfigError, EstimatorWarning
from .views import RebindsViews

_JOINT, _SITE, _BODY = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_BODY


@dataclass(frozen=True)
class FootFrame:
    """A foot frame given as a body plus an offset (for models without sole sites).

    Attributes:
        body: name of the foot's body.
        pos: (3,) [m] frame origin in the body frame (the sole, below the ankle axis).
        quat: (4,) wxyz body <- foot frame (x toward the toe, z up out of the sole).
    """

    body: str
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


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


class MujocoKinematics(RebindsViews):
    """Forward kinematics of a floating-base MuJoCo model, with its own ``MjData``.

    The free joint is placed at the world origin (only relative positions are used),
    its orientation derived from the IMU's; ``mj_kinematics`` and ``mj_comPos`` then
    give the foot frames and the CoM of the subtree of the free-joint body.

    Args:
        model: the robot model (not modified).
        joint_names: the estimated joints (hinge or slide), in the order of
            ``Sample.joint_pos``.
        imu_site: site whose frame is the IMU frame, on any body of the robot.
        foot_sites: (right, left) foot frames (origin on the sole below the ankle, x
            toward the toe, z up): each a site name or a :class:`FootFrame`.
        root_joint: name of the free joint; None finds the model's only free joint.
        fixed_joints: joint name -> value (rad or m; a wxyz quaternion for a ball joint)
            for joints the encoders do not give. Other joints stay at ``qpos0`` with a
            warning (``warn_unlisted=False`` silences it).

    Raises:
        ConfigError: an unknown name, a joint of the wrong type, a joint both estimated
            and fixed, an IMU or foot not below the floating base.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        joint_names: Sequence[str],
        imu_site: str,
        foot_sites: Sequence[str | FootFrame],
        root_joint: str | None = None,
        fixed_joints: Mapping[str, float | Sequence[float]] | None = None,
        warn_unlisted: bool = True,
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.joint_names = tuple(joint_names)
        self.imu_site = imu_site
        self.foot_sites = tuple(foot_sites)
        if len(self.foot_sites) != 2:
            raise ConfigError(f"foot_sites needs (right, left), got {self.foot_sites}")
        jid = find_free_joint(model, root_joint)
        self.root_joint_id = jid
        self.root_joint = name_of(model, _JOINT, jid)
        self.root_body = int(model.jnt_bodyid[jid])
        self.root_qposadr = int(model.jnt_qposadr[jid])
        self.root_dofadr = int(model.jnt_dofadr[jid])
        if len(set(self.joint_names)) != len(self.joint_names):
            raise ConfigError(f"joint_names lists a joint twice: {self.joint_names}")
        self.joint_qposadr = np.empty(len(self.joint_names), dtype=int)
        self.joint_dofadr = np.empty(len(self.joint_names), dtype=int)
        self.joint_ids = np.empty(len(self.joint_names), dtype=int)
        for k, name in enumerate(self.joint_names):
            j = element_id(model, _JOINT, name, "joint")
            if int(model.jnt_type[j]) not in ONE_DOF:
                raise ConfigError(f"joint {name!r} is not a hinge or slide joint")
            self.joint_ids[k] = j
            self.joint_qposadr[k] = model.jnt_qposadr[j]
            self.joint_dofadr[k] = model.jnt_dofadr[j]
        self.n_joints = len(self.joint_names)
        self._set_reference_pose(fixed_joints or {}, warn_unlisted)
        self.imu_site_id = element_id(model, _SITE, imu_site, "site")
        self.imu_body = int(model.site_bodyid[self.imu_site_id])
        imu_joints = chain_joints(model, self.root_body, self.imu_body)
        self.imu_on_root = not imu_joints
        self.imu_chain = tuple(name_of(model, _JOINT, j) for j in imu_joints)
        self._init_feet()
        # IMU site pose in the root body frame (constant when it is on the root body).
        self.imu_pos_in_root = np.array(model.site_pos[self.imu_site_id], dtype=float)
        self.imu_quat_in_root = np.array(model.site_quat[self.imu_site_id], dtype=float)
        self._root_from_imu_conj = np.empty(4)
        mujoco.mju_negQuat(self._root_from_imu_conj, self.imu_quat_in_root)
        self.total_mass = float(model.body_subtreemass[self.root_body])
        self._root_quat = np.empty(4)
        self._rel_quat = np.empty(4)
        self._out = FootKinematics()
        self.data.qpos[:] = self.qpos_ref
        self._bind_views()

    _VIEWS = (
        "_qpos_root_quat", "_qpos_joints", "_site_xpos", "_site_xmat", "_xpos", "_xmat",
        "_com", "_feet_rot9", "_root_rot9",
    )  # fmt: skip

    def _bind_views(self) -> None:
        """Views into ``self.data`` and ``self._out``, written or read in place (rebuilt
        after a copy: `RebindsViews`)."""
        a = self.root_qposadr
        self._qpos_root_quat = self.data.qpos[a + 3 : a + 7]  # a view, written in place
        adr = self.joint_qposadr
        contiguous = len(adr) > 0 and np.array_equal(adr, np.arange(adr[0], adr[0] + len(adr)))
        if contiguous:  # write into a view of the joints' qpos block
            self._qpos_joints = self.data.qpos[int(adr[0]) : int(adr[0]) + len(adr)]
            self._joint_index = slice(None)
        else:
            self._qpos_joints, self._joint_index = self.data.qpos, adr
        # MjData attribute access builds a new array each time: keep views once
        self._site_xpos, self._site_xmat = self.data.site_xpos, self.data.site_xmat
        self._xpos, self._xmat = self.data.xpos, self.data.xmat
        self._com = self.data.subtree_com[self.root_body]
        self._feet_rot9 = self._out.feet_rot.reshape(2, 9)
        self._root_rot9 = self._out.root_rot.reshape(9)

    # ------------------------------------------------------------------ set-up
    def _set_reference_pose(self, fixed: Mapping, warn_unlisted: bool) -> None:
        """``qpos_ref``: qpos0 with the fixed joints' values and the base at the origin."""
        m = self.model
        q = np.array(m.qpos0, dtype=float)
        estimated = set(self.joint_ids.tolist())
        self.fixed_joints: dict[str, np.ndarray] = {}
        for name, value in fixed.items():
            j = element_id(m, _JOINT, name, "joint")
            if j in estimated:
                raise ConfigError(f"joint {name!r} is both estimated and fixed")
            if j == self.root_joint_id:
                raise ConfigError(f"joint {name!r} is the floating base; it cannot be fixed")
            v = np.atleast_1d(np.asarray(value, dtype=float))
            nq = joint_nq(m, j)
            if v.shape != (nq,) or not np.isfinite(v).all():
                raise ConfigError(f"fixed joint {name!r} needs {nq} finite value(s), got {value}")
            a = int(m.jnt_qposadr[j])
            q[a : a + nq] = v
            self.fixed_joints[name] = v
        fixed_ids = {element_id(m, _JOINT, n, "joint") for n in self.fixed_joints}
        held = [
            name_of(m, _JOINT, j)
            for j in range(m.njnt)
            if j != self.root_joint_id and j not in estimated and j not in fixed_ids
        ]
        self.held_at_qpos0 = tuple(held)
        if held and warn_unlisted:
            warnings.warn(
                f"joints neither estimated nor fixed are held at qpos0: {held} "
                "(list them in joint_names or give fixed_joints)",
                EstimatorWarning,
                stacklevel=3,
            )
        a = self.root_qposadr
        q[a : a + 3] = 0.0
        q[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
        self.qpos_ref = q

    def _init_feet(self) -> None:
        """Per foot: body id, offset in the body frame, site id (-1 for a FootFrame)."""
        m = self.model
        bodies, sites, pos, rot = [], [], np.zeros((2, 3)), np.zeros((2, 3, 3))
        for i, f in enumerate(self.foot_sites):
            if isinstance(f, FootFrame):
                b = element_id(m, _BODY, f.body, "body")
                s = -1
                pos[i] = f.pos
                quat = np.asarray(f.quat, dtype=float)
                if quat.shape != (4,) or not np.linalg.norm(quat) > 0:
                    raise ConfigError(f"foot frame of body {f.body!r}: quat must be (4,) wxyz")
                r9 = np.empty(9)
                mujoco.mju_quat2Mat(r9, quat / np.linalg.norm(quat))
                rot[i] = r9.reshape(3, 3)
            else:
                s = element_id(m, _SITE, str(f), "site")
                b = int(m.site_bodyid[s])
            chain_joints(m, self.root_body, b)  # raises if not below the base
            bodies.append(b)
            sites.append(s)
        self.foot_body_ids = np.array(bodies, dtype=int)
        self.foot_site_ids = np.array(sites, dtype=int)
        self.feet_are_sites = bool((self.foot_site_ids >= 0).all())
        self.foot_pos_in_body, self.foot_rot_in_body = pos, rot
        if self.feet_are_sites:
            r, l = (int(i) for i in self.foot_site_ids)
            # a slice (a view, no copy) when the right and left sites are adjacent
            self._feet_index = slice(r, r + 2) if l == r + 1 else self.foot_site_ids

    # --------------------------------------------------------------- per sample
    def root_quat(self, imu_quat: np.ndarray, joint_pos: np.ndarray | None = None) -> np.ndarray:
        """Quaternion (4,) wxyz world <- root body from the IMU's world <- IMU quaternion.

        With the IMU below joints (a waist), their angles ``joint_pos`` (n_joints,) are
        needed: the IMU's pose relative to the base comes from the kinematics.
        """
        if self.imu_on_root:
            mujoco.mju_mulQuat(self._root_quat, imu_quat, self._root_from_imu_conj)
            return self._root_quat
        if joint_pos is None:
            raise ConfigError("the IMU is below joints: root_quat needs joint_pos")
        d = self.data
        self._qpos_root_quat[:] = (1.0, 0.0, 0.0, 0.0)
        self._qpos_joints[self._joint_index] = joint_pos
        mujoco.mj_kinematics(self.model, d)
        mujoco.mju_mat2Quat(self._rel_quat, self._site_xmat[self.imu_site_id])  # root <- IMU
        mujoco.mju_negQuat(self._rel_quat, self._rel_quat)
        mujoco.mju_mulQuat(self._root_quat, imu_quat, self._rel_quat)
        return self._root_quat

    def foot_frames(self, data: mujoco.MjData, pos: np.ndarray, rot: np.ndarray) -> None:
        """Write the foot frames of ``data`` (after kinematics): origins ``pos`` (2,3) [m]
        and rotations ``rot`` (2,3,3) world <- foot, world axes."""
        if self.feet_are_sites:
            pos[:] = data.site_xpos[self._feet_index]
            rot.reshape(2, 9)[:] = data.site_xmat[self._feet_index]
            return
        for i in (0, 1):
            s = int(self.foot_site_ids[i])
            if s >= 0:
                pos[i] = data.site_xpos[s]
                rot[i] = data.site_xmat[s].reshape(3, 3)
            else:
                b = int(self.foot_body_ids[i])
                r = data.xmat[b].reshape(3, 3)
                pos[i] = data.xpos[b] + r @ self.foot_pos_in_body[i]
                rot[i] = r @ self.foot_rot_in_body[i]

    def foot_jacobian(
        self, data: mujoco.MjData, i: int, point: np.ndarray, jacp: np.ndarray, jacr: np.ndarray
    ) -> None:
        """(3, nv) linear ``jacp`` and angular ``jacr`` Jacobians of foot ``i``'s frame,
        whose world origin is ``point`` (3,) [m]."""
        s = int(self.foot_site_ids[i])
        if s >= 0:
            mujoco.mj_jacSite(self.model, data, jacp, jacr, s)
        else:
            mujoco.mj_jac(self.model, data, jacp, jacr, point, int(self.foot_body_ids[i]))

    def forward(self, imu_quat: np.ndarray, joint_pos: np.ndarray) -> FootKinematics:
        """Foot poses relative to the CoM (world axes) for one sample.

        Args:
            imu_quat: (4,) unit quaternion wxyz, world <- IMU site frame.
            joint_pos: (n_joints,) [rad] (or [m] for slide joints).

        Returns:
            :class:`FootKinematics` (a reused object: copy what you keep).
        """
        out = self._out
        if self.imu_on_root:
            mujoco.mju_mulQuat(self._qpos_root_quat, imu_quat, self._root_from_imu_conj)
        else:
            self._qpos_root_quat[:] = self.root_quat(imu_quat, joint_pos)
        self._qpos_joints[self._joint_index] = joint_pos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        com = self._com
        if self.feet_are_sites:
            np.subtract(self._site_xpos[self._feet_index], com, out=out.feet_pos_rel_com)
            self._feet_rot9[:] = self._site_xmat[self._feet_index]
        else:
            self.foot_frames(self.data, out.feet_pos_rel_com, out.feet_rot)
            out.feet_pos_rel_com -= com
        np.subtract(com, self._site_xpos[self.imu_site_id], out=out.com_rel_imu)
        self._root_rot9[:] = self._xmat[self.root_body]
        return out
