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

Legs of any length (``chains.py``): the rows are the full Jacobians' (nv rows), so a
waist or spine DoF, on both legs' chains, carries both feet's wrenches. A leg's own
rows (its DoFs on no other chain) alone give its foot wrench: exactly (a square solve)
with 6 joints, by least squares with more, and with fewer (a 5-joint leg, rank 5) the
minimum-norm wrench: the component no joint of that leg feels is taken as zero. Rows of
DoFs the encoders do not give (fixed joints) are left out (weight 0): their efforts
are unknown. Per-sample data are plain arrays (``g`` (2, nv, 6), ``b`` (nv,), the own
DoF index arrays), what a compiled per-sample core would take as is.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .chains import leg_chains
from .dynamics import InverseDynamicsWrench
from .errors import ConfigError


class EffortRows:
    """Weighted rows ``G x ~= b`` of the equations of motion on the foot wrenches.

    Args:
        dynamics: the `InverseDynamicsWrench` whose ``MjData`` holds the current
            ``qfrc_inverse`` and kinematics (call its ``target`` first).
        base_force_sigma_n: noise of the free-joint force rows [N].
        base_moment_sigma_nm: noise of the free-joint moment rows [N*m].
        effort_sigma_nm: noise of a joint-effort row [N*m] (reading error): one value,
            or (n_joints,) per joint in ``Sample.joint_effort`` order.
    """

    def __init__(
        self,
        dynamics: InverseDynamicsWrench,
        base_force_sigma_n: float,
        base_moment_sigma_nm: float,
        effort_sigma_nm: float | np.ndarray,
    ) -> None:
        kin = dynamics.kin
        sig = np.broadcast_to(np.asarray(effort_sigma_nm, dtype=float), (kin.n_joints,))
        for name, v in (("base_force_sigma_n", base_force_sigma_n),
                        ("base_moment_sigma_nm", base_moment_sigma_nm),
                        ("effort_sigma_nm", float(sig.min()) if sig.size else 1.0)):  # fmt: skip
            if not v > 0:
                raise ConfigError(f"{name} must be > 0, got {v}")
        self.dyn = dynamics
        m = dynamics.model
        self.nv = m.nv
        v = kin.root_dofadr
        self.joint_dofs = np.asarray(kin.joint_dofadr, dtype=int)
        self.row_scale = np.zeros(m.nv)  # DoFs without an encoder (fixed joints): no row
        self.row_scale[self.joint_dofs] = 1.0 / sig
        self.row_scale[v : v + 3] = 1.0 / base_force_sigma_n
        self.row_scale[v + 3 : v + 6] = 1.0 / base_moment_sigma_nm
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self.g = np.zeros((2, m.nv, 6))  # per foot, columns of foot-frame [F, M]
        self.b = np.zeros(m.nv)
        self.feet_rot = np.zeros((2, 3, 3))
        self._feet_pos = np.zeros((2, 3))
        # the legs' chains and ranks at the reference pose, on a scratch MjData (the
        # dynamics' own keeps its base at the origin)
        scratch = mujoco.MjData(m)
        scratch.qpos[:] = kin.qpos_ref
        mujoco.mj_kinematics(m, scratch)
        mujoco.mj_comPos(m, scratch)
        kin.foot_frames(scratch, self._feet_pos, self.feet_rot)

        def jacobian(i: int) -> np.ndarray:
            kin.foot_jacobian(scratch, i, self._feet_pos[i], self._jacp, self._jacr)
            return np.vstack([self._jacp, self._jacr])

        self.chains = leg_chains(m, kin.root_body, tuple(kin.foot_body_ids), jacobian)
        # each leg's own estimated DoFs, in Sample.joint_pos order
        self.leg_dofs = [np.array([d for d in self.joint_dofs.tolist() if d in set(own.tolist())],
                                  dtype=int) for own in self.chains.own]  # fmt: skip
        for i, dofs in enumerate(self.leg_dofs):
            if dofs.size == 0:
                raise ConfigError(
                    f"the {('right', 'left')[i]} leg has no estimated joint of its own "
                    "between the base and its foot: the effort rows cannot see its load"
                )

    def build(self, joint_effort: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows for the current state and efforts ``joint_effort`` (n,) [N*m].

        Returns:
            g (2, nv, 6): per foot the scaled columns on its foot-frame wrench;
            b (nv,): the scaled right-hand side. Rows are divided by their noise.
        """
        d, kin = self.dyn.data, self.dyn.kin
        kin.foot_frames(d, self._feet_pos, self.feet_rot)
        for i in (0, 1):
            kin.foot_jacobian(d, i, self._feet_pos[i], self._jacp, self._jacr)
            r = self.feet_rot[i]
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
            if len(dofs) == 6:
                try:
                    out[i] = np.linalg.solve(a, self.b[dofs])
                    continue
                except np.linalg.LinAlgError:  # a stretched (singular) leg
                    pass
            # more or fewer than 6 own joints, or singular: least squares, minimum norm
            out[i] = np.linalg.lstsq(a, self.b[dofs], rcond=1e-9)[0]
        return out
