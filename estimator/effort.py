"""Joint efforts (motor currents) as equations on the foot wrenches.

With the floating-base inverse dynamics of the contact-free model (``dynamics.py``),
the equations of motion of the whole robot read

    J_R^T W_R + J_L^T W_L = qfrc_inverse(q, qd, qdd) - S^T tau          (nv rows)

where ``W_i`` = [F_i, M_i] is the ground wrench on foot i at its foot-frame origin
(world axes), ``J_i`` the (6, nv) Jacobian of that frame, ``tau`` the joint efforts.
The six free-joint rows are the centroidal equations of the full-dynamics preset;
each leg's joint rows involve only its own foot's wrench, which is what resolves
the load split between the feet in double support (an IMU and encoders cannot).

`EffortRows.build` returns these rows with the foot wrenches in foot-frame
coordinates (``W_i = blockdiag(R_i, R_i) w_i``), weighted by the inverse noise
of each row, for `qp.FootWrenchQP.build_from_rows`; `EffortRows.leg_wrenches`
solves each leg's rows alone (no contact assumption), the effort-implied load
used by contact detection (``contact.py``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .dynamics import InverseDynamicsWrench
from .errors import ConfigError


class EffortRows:
    """Weighted rows ``G x ~= b`` of the equations of motion on the foot wrenches.

    Args:
        dynamics: the `InverseDynamicsWrench` whose ``MjData`` holds the current
            ``qfrc_inverse`` and kinematics (call its ``target`` first).
        base_force_sigma_n: noise of the free-joint force rows [N].
        base_moment_sigma_nm: noise of the free-joint moment rows [N*m].
        effort_sigma_nm: noise of a joint-effort row [N*m] (reading error).
    """

    def __init__(
        self,
        dynamics: InverseDynamicsWrench,
        base_force_sigma_n: float,
        base_moment_sigma_nm: float,
        effort_sigma_nm: float,
    ) -> None:
        for name, v in (("base_force_sigma_n", base_force_sigma_n),
                        ("base_moment_sigma_nm", base_moment_sigma_nm),
                        ("effort_sigma_nm", effort_sigma_nm)):  # fmt: skip
            if not v > 0:
                raise ConfigError(f"{name} must be > 0, got {v}")
        self.dyn = dynamics
        kin = dynamics.kin
        m = dynamics.model
        self.nv = m.nv
        v = kin.root_dofadr
        self.row_scale = np.full(m.nv, 1.0 / effort_sigma_nm)
        self.row_scale[v : v + 3] = 1.0 / base_force_sigma_n
        self.row_scale[v + 3 : v + 6] = 1.0 / base_moment_sigma_nm
        self.joint_dofs = np.asarray(kin.joint_dofadr, dtype=int)
        self.site_ids = [int(s) for s in kin.foot_site_ids]
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self.g = np.zeros((2, m.nv, 6))  # per foot, columns of foot-frame [F, M]
        self.b = np.zeros(m.nv)
        self.feet_rot = np.zeros((2, 3, 3))
        # each leg's DoFs: the joints that move its foot frame (found once at qpos0, on
        # a scratch MjData: the dynamics' own keeps its base at the origin)
        scratch = mujoco.MjData(m)
        mujoco.mj_kinematics(m, scratch)
        mujoco.mj_comPos(m, scratch)
        self.leg_dofs = []
        for sid in self.site_ids:
            mujoco.mj_jacSite(m, scratch, self._jacp, self._jacr, sid)
            moved = np.abs(np.vstack([self._jacp, self._jacr])).sum(axis=0) > 0
            dofs = [int(j) for j in self.joint_dofs if moved[j]]
            self.leg_dofs.append(np.array(dofs, dtype=int))
        if any(len(x) != 6 for x in self.leg_dofs):
            raise ConfigError(
                "effort rows need 6 joints per leg between the base and each foot site, got "
                f"{[len(x) for x in self.leg_dofs]}"
            )

    def build(self, joint_effort: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows for the current state and efforts ``joint_effort`` (n,) [N*m].

        Returns:
            g (2, nv, 6): per foot the scaled columns on its foot-frame wrench;
            b (nv,): the scaled right-hand side. Rows are divided by their noise.
        """
        m, d = self.dyn.model, self.dyn.data
        for i, sid in enumerate(self.site_ids):
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, sid)
            r = d.site_xmat[sid].reshape(3, 3)
            self.feet_rot[i] = r
            np.matmul(self._jacp.T, r, out=self.g[i, :, :3])
            np.matmul(self._jacr.T, r, out=self.g[i, :, 3:])
        self.g *= self.row_scale[None, :, None]
        self.b[:] = d.qfrc_inverse
        self.b[self.joint_dofs] -= joint_effort
        self.b *= self.row_scale
        return self.g, self.b

    def leg_wrenches(self) -> np.ndarray:
        """(2, 6) foot-frame wrench [F, M] each leg's joint rows alone imply (last build).

        No contact assumption: a swinging foot gets ~0, a loaded one its load.
        """
        out = np.zeros((2, 6))
        for i, dofs in enumerate(self.leg_dofs):
            a = self.g[i, dofs, :]
            try:
                out[i] = np.linalg.solve(a, self.b[dofs])
            except np.linalg.LinAlgError:  # a stretched (singular) leg
                out[i] = np.linalg.lstsq(a, self.b[dofs], rcond=1e-9)[0]
        return out
