"""`EstimateBatch`: the compiled core's estimates of k samples, as arrays.

Field arrays have a leading sample axis (shapes, frames and units as the matching
`Estimate` fields). What costs time and is seldom needed, world-frame wrenches and
constraint names, is computed on request (`force_in_world`, `active_constraints`);
`estimate` builds one `Estimate` (the single-sample API's result).
"""

from __future__ import annotations

import numpy as np

from .sample import Estimate


class EstimateBatch:
    """Estimates of k samples (views into the core's flat output buffers).

    Attributes:
        corner_forces, corner_forces_smoothed: (k, 2n) [N].
        force_in_foot, moment_in_foot: (k, 2, 3) [N], [N*m], foot frames.
        cop_in_foot: (k, 4) [m]. target_wrench: (k, 6) [N, N*m] world.
        feet_rot: (k, 2, 3, 3) world <- foot rotations of each sample.
        contact: (k, 2) bool flags used. found: (k,) bool.
        code: (k,) int reason codes (`reason` gives the text).
        solve_time_us: (k,) [us] in DAQP. update_time_us: wall time of the call [us].
        failures: number of samples with ``found=False``.
    """

    def __init__(self, core, out_f: np.ndarray, out_i: np.ndarray, k: int,
                 update_time_us: float) -> None:  # fmt: skip
        nc = 2 * core.n
        self._core = core
        self.k = k
        sizes = (nc, nc, 12, 4, 6, 18, 1)
        f = np.split(out_f, np.cumsum([k * s for s in sizes])[:-1])
        self.corner_forces = f[0].reshape(k, nc)
        self.corner_forces_smoothed = f[1].reshape(k, nc)
        wrench = f[2].reshape(k, 2, 2, 3)
        self.force_in_foot, self.moment_in_foot = wrench[:, :, 0], wrench[:, :, 1]
        self.cop_in_foot = f[3].reshape(k, 4)
        self.target_wrench = f[4].reshape(k, 6)
        self.feet_rot = f[5].reshape(k, 2, 3, 3)
        self.solve_time_us = f[6] * 1e6
        isz = (2, 1, 1, 1, 2, core.m1, core.m2)
        g = np.split(out_i, np.cumsum([k * s for s in isz])[:-1])
        self.contact = g[0].reshape(k, 2).astype(bool)
        self.found = g[1].astype(bool)
        self.code, self._flag = g[2], g[3]
        self._pattern = g[4].reshape(k, 2)
        self._act1, self._act2 = g[5].reshape(k, core.m1), g[6].reshape(k, core.m2)
        self.update_time_us = update_time_us
        self.failures = int(k - np.count_nonzero(self.found))

    def reason(self, i: int) -> str:
        """The ``reason`` text of sample ``i``."""
        from .compiled import REASONS
        from .core_step import FINITE_FIELDS, NON_FINITE, QP1_FAILED, QP2_FAILED

        c = int(self.code[i])
        if c == NON_FINITE:
            j = int(self._flag[i])
            bad = FINITE_FIELDS[j] if j < len(FINITE_FIELDS) else "values (sum overflows)"
            return f"non-finite {bad} in sample"
        if c in (QP1_FAILED, QP2_FAILED):
            return f"QP {1 if c == QP1_FAILED else 2} failed: daqp exitflag {int(self._flag[i])}"
        return REASONS[c]

    def force_in_world(self) -> np.ndarray:
        """(k, 2, 3) [N] ground reaction force on each foot, world axes."""
        return np.einsum("kirc,kic->kir", self.feet_rot, self.force_in_foot)

    def moment_in_world(self) -> np.ndarray:
        """(k, 2, 3) [N*m] its moment about the foot-frame origin, world axes."""
        return np.einsum("kirc,kic->kir", self.feet_rot, self.moment_in_foot)

    def active_constraints(self, i: int) -> tuple[str, ...]:
        """Names of the rows active at sample ``i``'s QP solutions (QP 1, then QP 2)."""
        core, (p1, p2) = self._core, self._pattern[i].tolist()
        out: list[str] = []
        if p1 >= 0:
            out += [core.names1[p1][j] for j in np.flatnonzero(self._act1[i]).tolist()]
        if p2 >= 0:
            out += [core.names2[p2][j] for j in np.flatnonzero(self._act2[i]).tolist()]
        return tuple(out)

    def estimate(self, i: int) -> Estimate:
        """Sample ``i`` as an `Estimate` (fresh arrays)."""
        w = self.feet_rot[i]
        fw = np.matmul(w, self.force_in_foot[i][..., None])[..., 0]
        mw = np.matmul(w, self.moment_in_foot[i][..., None])[..., 0]
        found = bool(self.found[i])
        return Estimate(
            force_in_world=fw, moment_in_world=mw,
            force_in_foot=self.force_in_foot[i].copy(),
            moment_in_foot=self.moment_in_foot[i].copy(), cop_in_foot=self.cop_in_foot[i].copy(),
            corner_forces=self.corner_forces[i].copy(),
            corner_forces_smoothed=self.corner_forces_smoothed[i].copy(),
            contact=self.contact[i].copy(), target_wrench=self.target_wrench[i].copy(),
            active_constraints=self.active_constraints(i), violated_constraints=(),
            found=found, reason=self.reason(i),
            solve_time_us=float(self.solve_time_us[i]) if found else 0.0,
            update_time_us=self.update_time_us,
        )  # fmt: skip
