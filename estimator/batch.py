"""`EstimateBatch`: the compiled core's estimates of k samples, as arrays.

Field arrays have a leading sample axis (shapes, frames and units as the matching
`Estimate` fields). Constraint names, seldom needed and the costliest to produce, are
built on request (`active_constraints`); `estimate` builds one `Estimate` (the
single-sample API's result).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .sample import (
    Estimate,
    high_foot_note,
    implausible_reason,
    non_finite_reason,
    unloaded_note,
)

_new = object.__new__
_F_SIZES = ("corners", "smoothed", 12, 4, 6, 18, 12, 1, 2)
_I_SIZES = (2, 1, 1, 1, 2, "m1", "m2")


def segments(k: int, n_total: int, m1: int, m2: int) -> tuple[list[int], list[int]]:
    """Offsets of the fields in the flat float and int output buffers of k samples
    (the order of ``core_step.outputs``; ``n_total``: the corners of both feet)."""
    sub = {"corners": n_total, "smoothed": n_total, "m1": m1, "m2": m2}
    f, i = [0], [0]
    for s in _F_SIZES:
        f.append(f[-1] + k * sub.get(s, s))
    for s in _I_SIZES:
        i.append(i[-1] + k * sub.get(s, s))
    return f, i


class _lazy:
    """A field computed on first read and then kept in the instance's ``__dict__``
    (a non-data descriptor: a value assigned, e.g. by the dataclass ``__init__`` of
    ``dataclasses.replace``, takes precedence)."""

    def __init__(self, fn) -> None:
        self.fn, self.name = fn, fn.__name__

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


class EstimateBatch:
    """Estimates of k samples (views into one flat float and one flat int buffer,
    made when first read: a control step that reads two fields pays for two).

    Attributes:
        corner_forces, corner_forces_smoothed: (k, n_right + n_left) [N], the right
            foot's corners first.
        force_in_foot, moment_in_foot: (k, 2, 3) [N], [N*m], foot frames.
        force_in_world, moment_in_world: (k, 2, 3) [N], [N*m], world axes.
        cop_in_foot: (k, 4) [m]. target_wrench: (k, 6) [N, N*m] world.
        feet_rot: (k, 2, 3, 3) world <- foot rotations of each sample.
        contact: (k, 2) bool flags used. found: (k,) bool.
        code: (k,) int reason codes (`reason` gives the text).
        solve_time_us: (k,) [us] in DAQP. update_time_us: wall time of the call [us].
        failures: number of samples with ``found=False``.
    """

    def __init__(self, core, out_f: np.ndarray, out_i: np.ndarray, k: int,
                 update_time_us: float, failures: int) -> None:  # fmt: skip
        self._core = core
        self.k = k
        self._out_f, self._out_i = out_f, out_i
        self._f, self._i = core.segments(k)
        self.update_time_us = update_time_us
        self.failures = failures  # (counted by the compiled core)

    def _fv(self, j: int, shape: tuple) -> np.ndarray:
        return self._out_f[self._f[j] : self._f[j + 1]].reshape(shape)

    def _iv(self, j: int, shape: tuple) -> np.ndarray:
        return self._out_i[self._i[j] : self._i[j + 1]].reshape(shape)

    @_lazy
    def corner_forces(self) -> np.ndarray:
        return self._fv(0, (self.k, self._core.n_total))

    @_lazy
    def corner_forces_smoothed(self) -> np.ndarray:
        return self._fv(1, (self.k, self._core.n_total))

    @_lazy
    def force_in_foot(self) -> np.ndarray:
        return self._fv(2, (self.k, 2, 2, 3))[:, :, 0]

    @_lazy
    def moment_in_foot(self) -> np.ndarray:
        return self._fv(2, (self.k, 2, 2, 3))[:, :, 1]

    @_lazy
    def cop_in_foot(self) -> np.ndarray:
        return self._fv(3, (self.k, 4))

    @_lazy
    def target_wrench(self) -> np.ndarray:
        return self._fv(4, (self.k, 6))

    @_lazy
    def feet_rot(self) -> np.ndarray:
        return self._fv(5, (self.k, 2, 3, 3))

    @_lazy
    def force_in_world(self) -> np.ndarray:
        return self._fv(6, (self.k, 2, 2, 3))[:, 0]

    @_lazy
    def moment_in_world(self) -> np.ndarray:
        return self._fv(6, (self.k, 2, 2, 3))[:, 1]

    @_lazy
    def solve_time_us(self) -> np.ndarray:
        return self._fv(7, (self.k,)) * 1e6

    @_lazy
    def _aux(self) -> np.ndarray:
        return self._fv(8, (self.k, 2))

    @_lazy
    def contact(self) -> np.ndarray:
        return self._iv(0, (self.k, 2)).astype(bool)

    @_lazy
    def found(self) -> np.ndarray:
        return self._iv(1, (self.k,)).astype(bool)

    @_lazy
    def code(self) -> np.ndarray:
        return self._iv(2, (self.k,))

    @_lazy
    def _flag(self) -> np.ndarray:
        return self._iv(3, (self.k,))

    @_lazy
    def _pattern(self) -> np.ndarray:
        return self._iv(4, (self.k, 2))

    @_lazy
    def _act1(self) -> np.ndarray:
        return self._iv(5, (self.k, self._core.m1))

    @_lazy
    def _act2(self) -> np.ndarray:
        return self._iv(6, (self.k, self._core.m2))

    def corners_of(self, i: int, smoothed: bool = False) -> np.ndarray:
        """A copy of sample ``i``'s ``corner_forces`` (``corner_forces_smoothed`` if
        ``smoothed``) (n_right + n_left,) [N], read from the buffer (no field view)."""
        n = self._core.n_total
        a = self._f[1 if smoothed else 0] + (i % self.k) * n
        return self._out_f[a : a + n].copy()

    def contact_of(self, i: int) -> np.ndarray:
        """Sample ``i``'s ``contact`` flags (2,) bool, read from the buffer."""
        a = self._i[0] + 2 * (i % self.k)
        return self._out_i[a : a + 2].astype(bool)

    def reason(self, i: int) -> str:
        """The ``reason`` text of sample ``i``."""
        a = self._aux[i]
        return reason_text(self._core, int(self.code[i]), int(self._flag[i]), a[0], a[1])

    def active_constraints(self, i: int) -> tuple[str, ...]:
        """Names of the rows active at sample ``i``'s QP solutions (QP 1, then QP 2)."""
        p1, p2 = self._pattern[i].tolist()
        return active_names(self._core, p1, p2, self._act1[i], self._act2[i])

    def estimate(self, i: int) -> Estimate:
        """Sample ``i`` as an `Estimate` (fresh arrays)."""
        found = bool(self.found[i])
        return Estimate(
            force_in_world=self.force_in_world[i].copy(),
            moment_in_world=self.moment_in_world[i].copy(),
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


def reason_text(core, code: int, flag: int, aux0: float, aux1: float) -> str:
    """The ``reason`` of a sample from its code, flag and aux values (``core_step``):
    the texts of the Python reference (``pipeline.py``, ``Sample.problem``)."""
    from . import core_step as C

    if code == C.OK:
        if not flag:
            return "ok"
        notes = [
            high_foot_note(i, (aux0, aux1)[i], core.max_flag_h)
            for i, bit in enumerate((C.NOTE_R_HIGH, C.NOTE_L_HIGH))
            if flag & bit
        ]
        notes += [
            unloaded_note(i)
            for i, bit in enumerate((C.NOTE_R_UNLOADED, C.NOTE_L_UNLOADED))
            if flag & bit
        ]
        return "; ".join(notes)  # fmt: skip
    if code == C.NON_FINITE:
        return non_finite_reason(C.FIELDS[flag])
    if code == C.IMPLAUSIBLE:
        return implausible_reason(C.FIELDS[flag], float(aux0), core.limits)
    if code in (C.QP1_FAILED, C.QP2_FAILED):
        return f"QP {1 if code == C.QP1_FAILED else 2} failed: daqp exitflag {flag}"
    return _REASONS[code]


_REASONS = {
    1: "flight",
    4: "no orientation in sample (orientation_source='known')",
    8: "dynamics='effort-aware' needs joint_effort in the sample",
    10: "non-finite result (corner forces, CoP or ground wrench)",
}  # fmt: skip


def active_names(core, p1: int, p2: int, act1, act2) -> tuple[str, ...]:
    """Names of the flagged rows of QP 1 pattern ``p1`` and QP 2 pattern ``p2``
    (``act1``/``act2``: flags, arrays or lists, padded to the longest pattern)."""
    out: list[str] = []
    if p1 >= 0:
        a = act1 if isinstance(act1, list) else act1.tolist()
        out += [name for name, on in zip(core.names1[p1], a) if on]  # noqa: B905 (padded)
    if p2 >= 0:
        a = act2 if isinstance(act2, list) else act2.tolist()
        out += [name for name, on in zip(core.names2[p2], a) if on]  # noqa: B905
    return tuple(out)


class CoreEstimate(Estimate):
    """The `Estimate` of one sample of the compiled core (``CompiledCore.update``).

    The same fields, values and types as the reference's `Estimate`; the arrays are
    views of the call's own output buffers, each made when first read (a caller
    reading ``corner_forces`` pays for that view only), and the constraint names are
    built on request. Copies and pickles are plain `Estimate` s.
    """

    @classmethod
    def make(cls, core, out: np.ndarray, found: bool, reason: str, update_time_us: float):
        """The estimate in ``out``, the sample's float64 buffer of ``core_step.run1``
        (the float outputs, then the ints as int64 words)."""
        e = _new(cls)
        e.__dict__ = {"_core": core, "_out_f": out, "found": found, "reason": reason,
                      "update_time_us": update_time_us}  # fmt: skip
        return e

    @_lazy
    def _out_i(self) -> np.ndarray:
        return self._out_f[self._core._wf :].view(np.int64)

    def _f(self, j: int) -> np.ndarray:
        return self._out_f[self._core._views1[j]]

    @_lazy
    def force_in_world(self) -> np.ndarray:
        return self._f(6).reshape(2, 2, 3)[0]

    @_lazy
    def moment_in_world(self) -> np.ndarray:
        return self._f(6).reshape(2, 2, 3)[1]

    @_lazy
    def force_in_foot(self) -> np.ndarray:
        return self._f(2).reshape(2, 2, 3)[:, 0]

    @_lazy
    def moment_in_foot(self) -> np.ndarray:
        return self._f(2).reshape(2, 2, 3)[:, 1]

    @_lazy
    def cop_in_foot(self) -> np.ndarray:
        return self._f(3)

    @_lazy
    def corner_forces(self) -> np.ndarray:
        return self._f(0)

    @_lazy
    def corner_forces_smoothed(self) -> np.ndarray:
        return self._f(1)

    @_lazy
    def target_wrench(self) -> np.ndarray:
        return self._f(4)

    @_lazy
    def contact(self) -> np.ndarray:
        return self._out_i[:2].astype(bool)

    @_lazy
    def solve_time_us(self) -> float:
        return float(self._f(7)[0] * 1e6) if self.found else 0.0

    @_lazy
    def active_constraints(self) -> tuple[str, ...]:
        i = self._core._seg1[1]
        ints = self._out_i
        p1, p2 = ints[i[4] : i[5]].tolist()
        return active_names(self._core, p1, p2, ints[i[5] : i[6]], ints[i[6] : i[7]])

    def __reduce__(self):
        return (Estimate, tuple(getattr(self, f.name) for f in dataclasses.fields(Estimate)))
