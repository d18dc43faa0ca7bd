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
        external_force_sigma_n: prior std [N] of an unknown external force on the
            root body at its CoM (a push on the trunk), per world axis; 0: none. It is
            eliminated in closed form: the rows are projected so that the part of the
            free-joint residual such a force explains costs only its prior.
    """

    def __init__(
        self,
        dynamics: InverseDynamicsWrench,
        base_force_sigma_n: float,
        base_moment_sigma_nm: float,
        effort_sigma_nm: float | np.ndarray,
        external_force_sigma_n: float = 0.0,
    ) -> None:
        kin = dynamics.kin
        sig = np.broadcast_to(np.asarray(effort_sigma_nm, dtype=float), (kin.n_joints,))
        for name, v in (("base_force_sigma_n", base_force_sigma_n),
                        ("base_moment_sigma_nm", base_moment_sigma_nm),
                        ("effort_sigma_nm", float(sig.min()) if sig.size else 1.0)):  # fmt: skip
            if not v > 0:
                raise ConfigError(f"{name} must be > 0, got {v}")
        if not external_force_sigma_n >= 0:
            raise ConfigError(f"external_force_sigma_n must be >= 0, got {external_force_sigma_n}")
        self.ext_sigma = float(external_force_sigma_n)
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
        self.feet_rot = np.zeros((2, 3, 3))
        self._feet_pos = np.zeros((2, 3))
        self.chains = leg_chains_of(kin)
        # each leg's own estimated DoFs, in Sample.joint_pos order
        self.leg_dofs = [np.array([d for d in self.joint_dofs.tolist() if d in set(own.tolist())],
                                  dtype=int) for own in self.chains.own]  # fmt: skip
        # a leg with fewer than 6 own joints cannot see 6 - o wrench components; the
        # others' rows barely do (a nearly null direction): a prior row per unseen
        # component, "zero +- 10 sigma of the leg's efforts", keeps them from drifting
        self._prior = []
        rows = m.nv
        col = {d: k for k, d in enumerate(self.joint_dofs.tolist())}
        for dofs in self.leg_dofs:
            k = max(0, 6 - len(dofs))
            leg_sigma = float(np.mean(sig[[col[d] for d in dofs.tolist()]])) if len(dofs) else 1.0
            self._prior.append((rows, k, 1.0 / (10.0 * leg_sigma)))
            rows += k
        self.g = np.zeros((2, rows, 6))
        self.b = np.zeros(rows)
        for i, dofs in enumerate(self.leg_dofs):
            if dofs.size == 0:
                raise ConfigError(
                    f"the {('right', 'left')[i]} leg has no estimated joint of its own "
                    "between the base and its foot: the effort rows cannot see its load"
                )

    def build(self, joint_effort: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows for the current state and efforts ``joint_effort`` (n,) [N*m].

        Returns:
            g (2, m, 6): per foot the scaled columns on its foot-frame wrench (m = nv,
            plus one prior row per wrench component a short leg cannot see);
            b (m,): the scaled right-hand side. Rows are divided by their noise.
        """
        d, kin, nv = self.dyn.data, self.dyn.kin, self.nv
        kin.foot_frames(d, self._feet_pos, self.feet_rot)
        for i in (0, 1):
            kin.foot_jacobian(d, i, self._feet_pos[i], self._jacp, self._jacr)
            r = self.feet_rot[i]
            np.matmul(self._jacp.T, r, out=self.g[i, :nv, :3])
            np.matmul(self._jacr.T, r, out=self.g[i, :nv, 3:])
        self.g[:, :nv] *= self.row_scale[None, :, None]
        b = self.b
        b[:nv] = d.qfrc_inverse
        b[self.joint_dofs] -= joint_effort
        b[:nv] *= self.row_scale
        for i, (r0, k, scale) in enumerate(self._prior):
            if k:  # the leg's unseen wrench directions: right singular vectors of its rows
                vt = np.linalg.svd(self.g[i, self.leg_dofs[i], :])[2]
                self.g[i, r0 : r0 + k] = scale * vt[6 - k :]
        if self.ext_sigma > 0:
            self._eliminate_external_force()
        return self.g, b

    def _eliminate_external_force(self) -> None:
        """Minimise over an external force f at the root body's CoM in closed form.

        With H (6, 3) its scaled free-joint columns, ``min_f ||r + H f||^2 +
        ||f / s||^2 = r^T M r``, ``M = I - H (H^T H + I / s^2)^-1 H^T``; with
        H = U S V^T, ``M^(1/2) = I - U diag(1 - sqrt(mu)) U^T``, ``mu = 1 / (1 + s^2 S^2)``.
        Only the six free-joint rows change.
        """
        m, d = self.dyn.model, self.dyn.data
        body = self.dyn.kin.root_body
        mujoco.mj_jac(m, d, self._jacp, self._jacr, d.xipos[body], body)
        v = self.dyn.kin.root_dofadr
        h = self._jacp[:, v : v + 6].T * self.row_scale[v : v + 6, None]  # (6, 3)
        u, sv, _ = np.linalg.svd(h, full_matrices=False)
        shrink = 1.0 - 1.0 / np.sqrt(1.0 + (self.ext_sigma * sv) ** 2)  # 1 - sqrt(mu)
        base_g = self.g[:, v : v + 6, :]  # (2, 6, 6), a view
        base_g -= u @ (shrink[:, None] * np.einsum("ka,fkc->fac", u, base_g))
        base_b = self.b[v : v + 6]
        base_b -= u @ (shrink * (u.T @ base_b))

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


def leg_chains_of(kin):
    """The `LegChains` of a `MujocoKinematics`; ranks at its reference pose with every
    estimated joint at 0.3 rad (a generic pose: straight legs are singular)."""
    m = kin.model
    data = mujoco.MjData(m)
    data.qpos[:] = kin.qpos_ref
    data.qpos[kin.joint_qposadr] += 0.3
    mujoco.mj_kinematics(m, data)
    mujoco.mj_comPos(m, data)
    pos, rot = np.zeros((2, 3)), np.zeros((2, 3, 3))
    kin.foot_frames(data, pos, rot)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))

    def jacobian(i: int) -> np.ndarray:
        kin.foot_jacobian(data, i, pos[i], jp, jr)
        return np.vstack([jp, jr])

    return leg_chains(m, kin.root_body, tuple(kin.foot_body_ids), jacobian)
