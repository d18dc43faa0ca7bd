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

from . import core_layout as L
from . import native
from .batch import CoreEstimate, EstimateBatch, reason_text, segments
from .core_inputs import check_lengths
from .core_inputs import rows as _rows
from .errors import ConfigError, EstimatorWarning, ShapeError
from .sample import Estimate

_PATTERNS1 = ((True, False), (False, True), (True, True))
_PATTERNS2 = ((0,), (1,), (0, 1))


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


def _f(*shape):
    return np.zeros(shape, dtype=np.float64)


def _i(*shape):
    return np.zeros(shape, dtype=np.int64)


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
        est, cfg, nt = self.est, self.est.config, self.n_total
        self._rne_ok = est.dynamics is not None and native.rne_matches_inverse(est.dynamics.model)
        q1, q2 = est.qp1, est.qp2
        probs1 = [q1._cache.get(c) or q1._make(c) for c in _PATTERNS1]
        self.names1 = [p[0].names for p in probs1]
        self.m1 = m1 = max(len(p[0].lower) for p in probs1)
        a1, lo1, up1 = _f(3, m1 * 12), _f(3, m1), _f(3, m1)
        se1, feet1 = np.zeros((3, m1), dtype=np.int32), -np.ones((3, 2), dtype=np.int64)
        for j, (prob, feet, _) in enumerate(probs1):
            m = len(prob.lower)
            a1[j, : prob.A.size] = prob.A.ravel()
            lo1[j, :m], up1[j, :m], se1[j, :m] = prob.lower, prob.upper, prob.sense
            feet1[j, : len(feet)] = feet
        nfeet1 = np.array([len(p[1]) for p in probs1], dtype=np.int64)
        m1s = np.array([len(p[0].lower) for p in probs1], dtype=np.int64)
        rows_e = est.effort_rows.g.shape[1] if est.effort_rows is not None else 1
        self._qp1 = (nfeet1, feet1, m1s, a1, lo1, up1, se1, _f(144), _f(12), _f(12), _f(m1),
                     np.zeros(m1, dtype=np.int32), _f(6, 12), _f(rows_e, 12), _i(32))  # fmt: skip
        probs2 = [q2._cache.get(f) or q2._make(f) for f in _PATTERNS2]
        self.names2 = [p[0].names for p in probs2]
        self.m2 = m2 = max(len(p[0].lower) for p in probs2)
        nv2 = np.array([p[0].nb for p in probs2], dtype=np.int64)
        m2s = np.array([len(p[0].lower) for p in probs2], dtype=np.int64)
        rmax = max(p[3].shape[1] for p in probs2)
        p2, a2 = _f(3, nt**2), _f(3, max(p[0].A.size for p in probs2))
        lo2, up2, se2 = _f(3, m2), _f(3, m2), np.zeros((3, m2), dtype=np.int32)
        ct2, sc2, lin2 = _f(3, nt * 4), _f(3, 4), _f(3, nt * rmax)
        rlen = np.zeros(3, dtype=np.int64)
        for j, (prob, ct, scale, lin, _) in enumerate(probs2):
            m = len(prob.lower)
            p2[j, : prob.P.size] = prob.P.ravel()
            a2[j, : prob.A.size] = prob.A.ravel()
            lo2[j, :m], up2[j, :m], se2[j, :m] = prob.lower, prob.upper, prob.sense
            ct2[j, : ct.size] = ct.ravel()
            sc2[j, : scale.size] = scale
            lin2[j, : lin.size] = lin.ravel()
            rlen[j] = lin.shape[1]
        self._qp2 = (nv2, m2s, p2, a2, lo2, up2, se2, ct2, sc2, lin2, rlen, _f(m2), _f(m2),
                     _f(rmax), _f(nt), _f(nt), _f(m2), np.zeros(m2, dtype=np.int32),
                     _i(32))  # fmt: skip
        kmax = max(len(h[1]) for h in est._hulls)
        hk, hn, ho, hv = _i(2), _f(2, kmax, 2), _f(2, kmax), _f(2, kmax, 2)
        for i, (normals, offsets, verts) in enumerate(est._hulls):
            kk = len(offsets)
            hk[i], hn[i, :kk], ho[i, :kk], hv[i, :kk] = kk, normals, offsets, verts
        self._hull = L.Hull(hk, hn, ho, hv)
        ce = est.contact_estimator
        th = ce.th
        flight = -1.0 if ce.flight_force_n is None else float(ce.flight_force_n)
        pts = _f(2, max(self.counts), 2)  # each foot's points, padded to the longer
        for i, foot in enumerate(ce.points):
            pts[i, : len(foot)] = foot
        self._contact_const = (
            pts, _ints(self.counts),
            np.array([th.on_planned_n, th.off_planned_n, th.on_unplanned_n,
                      th.off_unplanned_n, th.max_height_m, th.touch_height_m, flight,
                      th.off_qp_n, float(th.off_leg_samples),
                      float(th.off_leg_rule == "mean"), float(th.off_leg_mean_share),
                      -1.0 if th.on_max_height_m is None else float(th.on_max_height_m)]),
        )  # fmt: skip
        self.max_flag_h = float(est.max_flag_height_m)
        self.limits = lim = est._limits
        limits = np.array([lim.accelerometer, lim.gyro, lim.joint_pos, lim.joint_vel,
                           lim.joint_effort, lim.orientation_norm_tol, lim.min_dt_s,
                           lim.max_dt_s])  # fmt: skip
        dyn_mode = {"com": 0, "inverse-dynamics": 1, "effort-aware": 2}[cfg.dynamics]
        self._cfg = L.Cfg(
            dyn_mode, int(cfg.contact_source == "estimated"),
            {"filter": 0, "known": 1, "auto": 2}[cfg.orientation_source],
            int(est.dynamics is not None), int(est.effort_rows is not None), *self.counts,
            int(cfg.qp2_mode == "exact"), int(cfg.project_cop_into_hull),
            int(cfg.qp2_fast_path), int(cfg.paper_cop_sign), float(est.robot.mass),
            est.orientation.kp, est.orientation.ki, est.orientation.gravity_norm,
            est.orientation.accel_gate, q1.linear_factor, q1.weight, cfg.ds_com_share_weight,
            cfg.min_force_n, est.kalman.q, est.kalman.r, self.max_flag_h,
            np.ascontiguousarray(est.robot.gravity, dtype=np.float64), limits,
        )  # fmt: skip

    def _new_state(self) -> dict:
        nt, est = self.n_total, self.est
        nj = est.n_joints
        return dict(
            dyn=L.DynState(_f(nj), _f(nj), _f(3), _f(nj), _f(3)),
            contact=_i(2),
            low=_i(2),
            win=_f(2, int(est.contact_estimator.th.off_leg_samples)),
            on_n=_i(2),
            state=L.State(
                _f(16),
                _f(nt),
                _f(nt),
                _f(nt),
                _f(2, 6),
                _f(4),
                _i(2),
                _f(6),
                np.tile(np.eye(3), (2, 1, 1)),
                _i(self.m1),
                _i(self.m2),
                -np.ones(2, dtype=np.int64),
            ),  # fmt: skip
        )

    def _bind(self) -> None:
        """The table of every array, the ``MjData`` buffers read afresh (after a copy
        the estimator's objects hold new ones)."""
        est = self.est
        kin = est.robot.kinematics
        d = kin.data
        kt = L.Kin(
            kin.model._address, d._address, d.qpos, d.xpos, d.xmat, d.site_xpos, d.site_xmat,
            d.subtree_com, kin.root_qposadr, _ints(kin.joint_qposadr), kin.imu_site_id,
            int(kin.imu_on_root), kin._root_from_imu_conj, _ints(kin.foot_site_ids),
            _ints(kin.foot_body_ids), _c(kin.foot_pos_in_body), _c(kin.foot_rot_in_body),
            kin.root_body,
        )  # fmt: skip
        dy = est.dynamics
        if dy is not None:
            dd = dy.data
            dt = L.Dyn(
                dy.model._address, dd._address, dd.qpos, dd.qvel, dd.qacc, dd.qfrc_inverse,
                dd.xmat, dd.xpos, dd.site_xpos, dd.site_xmat, dd.subtree_com, dd.xipos,
                kin.root_qposadr, kin.root_dofadr, _ints(kin.joint_qposadr),
                _ints(kin.joint_dofadr), _c(dy._r_root_imu), _c(kin.imu_pos_in_root),
                dy._qdd.cutoff_hz, dy._alpha.cutoff_hz, _f(3, dy.model.nv),
                _f(3, dy.model.nv), _f(6), int(self._rne_ok), _c(dy.model.dof_armature),
            )  # fmt: skip
        else:  # never read (has_dyn = 0); same types as a real one
            dt = L.Dyn(0, 0, _f(1), _f(1), _f(1), _f(1), _f(1, 9), _f(1, 3), _f(1, 3),
                       _f(1, 9), _f(1, 3), _f(1, 3), 0, 0, _i(1), _i(1), _f(3, 3), _f(3), 0.0, 0.0,
                       _f(3, 1), _f(3, 1), _f(6), 0, _f(1))  # fmt: skip
        er = est.effort_rows
        if er is not None:
            legs = er.leg_dofs
            ld = -np.ones((2, max(1, max(len(x) for x in legs))), dtype=np.int64)
            for i, x in enumerate(legs):
                ld[i, : len(x)] = x
            pr = er._prior
            et = L.Effort(
                er.nv, _c(er.row_scale), _ints(er.joint_dofs), er.g, er.b,
                _ints([p[0] for p in pr]), _ints([p[1] for p in pr]),
                np.array([p[2] for p in pr], dtype=np.float64), ld,
                _ints([len(x) for x in legs]), _f(2, 3), _f(2, 3, 3), _f(3, er.nv),
                _f(3, er.nv), er.ext_sigma,
            )  # fmt: skip
        else:
            et = L.Effort(1, _f(1), _i(1), _f(2, 1, 6), _f(1), _i(2), _i(2), _f(2), _i(2, 1),
                          _i(2), _f(2, 3), _f(2, 3, 3), _f(3, 1), _f(3, 1), 0.0)  # fmt: skip
        st = self._state
        groups = (
            self._cfg, kt, dt, st["dyn"], et,
            L.Contact(*self._contact_const, st["contact"], st["low"], st["win"], st["on_n"]),
            L.QP1(*self._qp1), L.QP2(*self._qp2), self._hull, st["state"],
        )  # fmt: skip
        self._groups = groups  # keeps every array of the table alive
        self._table, self._ftab = L.pack(groups)
        self._flags = np.zeros(3, dtype=np.int64)
        self._wf, self._wi = _out_widths(self.n_total, self.m1, self.m2)
        self._seg1 = segments(1, self.n_total, self.m1, self.m2)
        f = self._seg1[0]
        self._views1 = [slice(f[j], f[j + 1]) for j in range(len(f) - 1)]
        self._segs: dict[int, tuple] = {}
        self._dts: dict[int, np.ndarray] = {}

    def segments(self, k: int) -> tuple[list[int], list[int]]:
        """`batch.segments` of k samples of this core (cached per k)."""
        seg = self._segs.get(k)
        if seg is None:
            seg = self._segs[k] = segments(k, self.n_total, self.m1, self.m2)
        return seg

    def __getstate__(self) -> dict:
        s = self.__dict__.copy()
        for k in ("_groups", "_table", "_ftab"):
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
        _run(self._table, self._ftab, acc, gyr, jp, jv, eff, ori, con, dt, flags, out_f, out_i,
             self.m1, self.m2)  # fmt: skip
        batch = EstimateBatch(self, out_f, out_i, k, (time.perf_counter() - t0) * 1e6)
        if batch.failures and warn:
            for i in np.flatnonzero(np.isin(batch.code, _WARNED)).tolist():
                warnings.warn(f"estimator: {batch.reason(i)}; holding the previous estimate",
                              EstimatorWarning, stacklevel=3)  # fmt: skip
        return batch

    def update(self, sample) -> Estimate:
        """One (validated) `Sample` through the compiled core (`core_step.run1`); the
        `Estimate` the reference gives (a `CoreEstimate`: its arrays views of one fresh
        buffer, each made when first read)."""
        t0 = time.perf_counter()
        if self._table is None:
            self._bind()
        jp, jv, eff, ori = sample.joint_pos, sample.joint_vel, sample.joint_effort, (
            sample.orientation)  # fmt: skip
        acc = sample.accelerometer
        has = (jv is not None) | (eff is not None) << 1 | (ori is not None) << 2
        out_f, out_i = np.empty(self._wf), np.empty(self._wi, dtype=np.int64)
        fast = _run1(self._table, self._ftab, acc, sample.gyro, jp, jp if jv is None else jv,
                     jp if eff is None else eff, acc if ori is None else ori, sample.contact,
                     sample.dt_s, has, out_f, out_i, self.m1, self.m2)  # fmt: skip
        if fast >= 0:  # found, no notes: "ok" or "flight"
            return CoreEstimate.make(self, out_f, out_i, True, _FAST_REASONS[fast],
                                     (time.perf_counter() - t0) * 1e6)  # fmt: skip
        if fast == -2:
            check_lengths(sample)
        i = self._seg1[1]
        code, flag = out_i[i[2]].item(), out_i[i[3]].item()
        f = self._seg1[0]
        reason = reason_text(self, code, flag, out_f[f[8]], out_f[f[8] + 1])
        if code in _WARNED:
            warnings.warn(f"estimator: {reason}; holding the previous estimate",
                          EstimatorWarning, stacklevel=3)  # fmt: skip
        return CoreEstimate.make(self, out_f, out_i, out_i[i[1]].item() == 1, reason,
                                 (time.perf_counter() - t0) * 1e6)  # fmt: skip


_FAST_REASONS = ("ok", "flight")  # by `core_step.run1` code
_WARNED = (5, 6, 10)  # ``core_step.WARNED``: the failures the reference warns of


def _ints(x) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.int64).reshape(-1))


def _c(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def _out_widths(n_total: int, m1: int, m2: int) -> tuple[int, int]:
    from .core_step import out_widths

    return out_widths(n_total, m1, m2)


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


def _run(*args) -> None:
    """``core_step.run`` (imported on first use: numba compiles or loads it then)."""
    global _run
    from .core_step import run

    _run = run
    run(*args)


def _run1(*args) -> int:
    """``core_step.run1`` (imported on first use, as `_run`)."""
    global _run1
    from .core_step import run1

    _run1 = run1
    return run1(*args)
