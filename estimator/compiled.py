"""`CompiledCore`: the estimator's per-sample pipeline compiled with numba.

Built from a `ContactForceEstimator` (the readable reference, ``pipeline.py``): the
constant arrays come from its builders (QP rows and bounds, QP 2's Hessian and
equality map, contact hulls, effort-row scales, leg DoF chains), the ``MjData``
buffers are those of its `MujocoKinematics` and `InverseDynamicsWrench`, so both paths
share one model description. Filter state (orientation, differentiation, contacts,
Kalman, last estimate) lives in the core's arrays while the core runs.

Supported: every preset (``paper``, ``full-dynamics``, ``effort-aware``), centroidal and
effort rows, the pyramid-CoP and the contact-wrench-cone rows, estimated or planned
contacts, any number of contact points on each foot (the feet's counts may differ: the
corner vectors hold the right foot's ``n_right`` values, then the left's, as in the
reference), any chain length, IMU on any body, feet as sites
or bodies, the ``known``/``auto`` orientation sources, the paper's literal options, and
every rule of the reference (`InputLimits` checks, flags against foot heights, flight,
holds of bad samples and failed or non-finite results, the push-force elimination).
Not supported (the Python path runs): ``method="pinv"``, a solver other than
``"daqp"``, kinematics other than `MujocoKinematics`. `supported` says why not.

The compiled code is cached on disk by numba (``cache=True``, in ``__pycache__`` next
to these modules or ``NUMBA_CACHE_DIR``): the first process compiles (tens of seconds),
every later one, spawned workers included, loads it.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from . import core_pack as P
from . import native
from .batch import CoreEstimate, EstimateBatch, reason_text, segments
from .core_inputs import check_lengths
from .core_inputs import rows as _rows
from .errors import ConfigError, EstimatorWarning, MissingInputError, ShapeError
from .sample import Estimate


def supported(est) -> str | None:
    """None if `CompiledCore` can run ``est``'s configuration, else why not."""
    from .robot import MujocoKinematics

    cfg = est.config
    if cfg.method != "qp":
        return f"method={cfg.method!r}"
    if cfg.solver != "daqp":
        return f"solver={cfg.solver!r}"
    if not isinstance(est.robot.kinematics, MujocoKinematics):
        return "kinematics other than MujocoKinematics"
    if not native.available():
        return "numba or the MuJoCo/DAQP libraries are not loadable"
    if not native.daqp_layout_ok():
        return "DAQP's C structs differ from the layout the core writes"
    return None


def make_core(est) -> CompiledCore | None:
    """The `CompiledCore` of ``est`` if its config's ``core`` asks for one and it can run
    the configuration, else None (``est.core_unsupported`` says why)."""
    est._last_batch = None
    est.core_unsupported = "core='python'"
    if est.config.core == "python":
        return None
    why = supported(est)
    est.core_unsupported = why
    if why is None:
        return CompiledCore(est)
    if est.config.core == "compiled":
        raise ConfigError(f"core='compiled' cannot run this configuration: {why}")
    return None


class CompiledCore:
    """The compiled twin of one `ContactForceEstimator` (built by it, ``core="compiled"``).

    Use `update_arrays` (a control step's k samples at once) or `update` (one `Sample`);
    `reset` forgets all state.
    """

    def __init__(self, est) -> None:
        self.est = est
        self.counts = tuple(int(c) for c in est.corner_counts)  # (n_right, n_left)
        self.n_total = sum(self.counts)  # length of a corner vector
        self._build_constants()
        self._state = self._new_state()
        self._bind()
        self.reset()

    # ----------------------------------------------------------------- set-up
    def _build_constants(self) -> None:
        P.build_constants(self)

    def _new_state(self) -> dict:
        return P.new_state(self)

    def _bind(self) -> None:
        """The table of every array, the ``MjData`` buffers read afresh (after a copy
        the estimator's objects hold new ones): ``core_pack.bind``."""
        P.bind(self)

    def segments(self, k: int) -> tuple[list[int], list[int]]:
        """`batch.segments` of k samples of this core (cached per k)."""
        seg = self._segs.get(k)
        if seg is None:
            seg = self._segs[k] = segments(k, self.n_total, self.m1, self.m2)
        return seg

    def __getstate__(self) -> dict:
        s = self.__dict__.copy()
        for k in ("_groups", "_table"):
            s.pop(k, None)
        return s

    def __setstate__(self, s: dict) -> None:
        # bound at the first use: during a deepcopy or unpickling the owning
        # estimator's attributes may not be restored yet
        self.__dict__.update(s)
        self._table = None

    def reset(self) -> None:
        """Forget all filter state and the last estimate."""
        st = self._state
        s = st["state"]
        for a in s:
            a[...] = 0
        s.feet_rot[:] = np.eye(3)
        s.pattern[:] = -1
        s.sc[0] = 1.0  # quaternion (1, 0, 0, 0)
        s.sc[8] = self.est.kalman.p0
        s.sc[9] = s.sc[10] = 1.0  # differentiation and contact histories empty
        for a in st["dyn"]:
            a[:] = 0.0
        st["contact"][:] = 0
        st["low"][:] = 0
        st["win"][:] = 0.0
        st["on_n"][:] = 0

    # ------------------------------------------------------------------ running
    def update_arrays(
        self, accelerometer, gyro, joint_pos, contact, dt_s, joint_vel=None,
        orientation=None, joint_effort=None, warn=True,
    ) -> EstimateBatch:  # fmt: skip
        """Estimate k samples in one compiled call (see
        ``ContactForceEstimator.update_arrays`` for the arguments)."""
        t0 = time.perf_counter()
        if self._table is None:
            self._bind()
        nj = self.est.n_joints
        acc = _rows("accelerometer", accelerometer, 3)
        k = acc.shape[0]
        gyr = _rows("gyro", gyro, 3, k)
        jp = _rows("joint_pos", joint_pos, nj, k)
        flags = self._flags
        flags[0], flags[1], flags[2] = joint_vel is not None, joint_effort is not None, (
            orientation is not None)  # fmt: skip
        jv = _rows("joint_vel", joint_vel, nj, k) if flags[0] else jp
        eff = _rows("joint_effort", joint_effort, nj, k) if flags[1] else jp
        ori = _rows("orientation", orientation, 4, k) if flags[2] else acc
        con = np.asarray(contact)
        if con.shape != (k, 2):
            raise ShapeError("contact", (k, 2), con.shape)
        con = con.astype(np.int64)
        if isinstance(dt_s, float):  # one step for every sample (the common case)
            if dt_s <= 0:  # (NaN passes: the sample check reports it)
                raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
            dt = self._dts.get(k)
            if dt is None or dt[0] != dt_s:
                dt = self._dts[k] = np.full(k, dt_s)
        else:
            dt = np.ascontiguousarray(np.broadcast_to(np.asarray(dt_s, dtype=np.float64), (k,)))
            if (dt <= 0).any():
                raise ValueError(f"dt_s must be > 0 s, got {dt[dt <= 0][0]}")
        out_f, out_i = np.empty(k * self._wf), np.empty(k * self._wi, dtype=np.int64)
        failures = _run(self._table, acc, gyr, jp, jv, eff, ori, con, dt, flags, out_f, out_i)
        batch = EstimateBatch(self, out_f, out_i, k, (time.perf_counter() - t0) * 1e6, failures)
        if batch.failures and warn:
            for i in np.flatnonzero(np.isin(batch.code, _WARNED)).tolist():
                warnings.warn(f"estimator: {batch.reason(i)}; holding the previous estimate",
                              EstimatorWarning, stacklevel=3)  # fmt: skip
        return batch

    def update(self, sample) -> Estimate:
        """``ContactForceEstimator.update`` of one `Sample` through the compiled core
        (`core_step.run1`), in one Python frame: its input errors (ShapeError,
        MissingInputError), the `Estimate` the reference gives (a `CoreEstimate`: its
        arrays views of one fresh buffer, each made when first read) and the
        estimator's `last`."""
        t0 = _clock()
        table = self._table
        if table is None:
            self._bind()
            table = self._table
        jp = sample.joint_pos
        if jp.shape != self._jp_shape:
            raise ShapeError("joint_pos", self._jp_shape, jp.shape)
        jv, eff, ori, acc = sample.joint_vel, sample.joint_effort, sample.orientation, (
            sample.accelerometer)  # fmt: skip
        has = (jv is not None) | (eff is not None) << 1 | (ori is not None) << 2
        out = _empty(self._w1)  # the float outputs, then the ints (int64 words), scratch
        fast = _run1(table, acc, sample.gyro, jp, jp if jv is None else jv,
                     jp if eff is None else eff, acc if ori is None else ori, sample.contact,
                     sample.dt_s, has, out)  # fmt: skip
        if fast >= 0:  # found, no notes: "ok" or "flight" (`CoreEstimate.make`, inline)
            e = _new(CoreEstimate)
            e.__dict__ = {"_core": self, "_out_f": out, "found": True,
                          "reason": _FAST_REASONS[fast],
                          "update_time_us": (_clock() - t0) * 1e6}  # fmt: skip
            est = self.est
            est._last, est._last_batch = e, None  # (the `last` setter's work)
            return e
        return self._update_rest(sample, out, fast, t0)

    def _update_rest(self, sample, out: np.ndarray, fast: int, t0: float) -> Estimate:
        """`update` for any outcome but a plain "ok" or "flight": the input errors the
        compiled code reported (in the reference's order: its effort check comes first,
        and nothing moved the filter state), the reason, its warning."""
        from .pipeline import _NO_EFFORT  # (pipeline imports this module)

        est = self.est
        if sample.joint_effort is None and est.config.dynamics == "effort-aware":
            raise MissingInputError(_NO_EFFORT)
        if fast == -2:
            check_lengths(sample)
        out_i = out[self._wf :].view(np.int64)
        i = self._seg1[1]
        code, flag = out_i[i[2]].item(), out_i[i[3]].item()
        f = self._seg1[0]
        reason = reason_text(self, code, flag, out[f[8]], out[f[8] + 1])
        if code in _WARNED:
            warnings.warn(f"estimator: {reason}; holding the previous estimate",
                          EstimatorWarning, stacklevel=4)  # fmt: skip
        found = out_i[i[1]].item() == 1
        e = CoreEstimate.make(self, out, found, reason, (_clock() - t0) * 1e6)
        if found:
            est._last, est._last_batch = e, None
        return e


_FAST_REASONS = ("ok", "flight")  # by `core_step.run1` code
_clock, _empty, _new = time.perf_counter, np.empty, object.__new__
_WARNED = (5, 6, 10)  # ``core_step.WARNED``: the failures the reference warns of


def cache_stats() -> tuple[int, int]:
    """(loaded from numba's on-disk cache, compiled) in this process, summed over the
    core's entry points (``core_step.run``, the batch one, and ``run1``, the
    single-sample one, which calls ``run`` inside compiled code)."""
    from . import core_step

    hits = misses = 0
    for fn in (core_step.run, core_step.run1):
        hits += sum(fn.stats.cache_hits.values())
        misses += sum(fn.stats.cache_misses.values())
    return hits, misses


def _run(*args) -> int:
    """``core_step.run`` (imported on first use: numba compiles or loads it then)."""
    global _run
    from .core_step import run

    _run = run
    return run(*args)


def _run1(*args) -> int:
    """``core_step.run1`` (imported on first use, as `_run`)."""
    global _run1
    from .core_step import run1

    _run1 = run1
    return run1(*args)
