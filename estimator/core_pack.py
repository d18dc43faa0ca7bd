"""How a `compiled.CompiledCore` packs its estimator into the compiled core's table.

`build_constants` takes the constant arrays from the reference's builders (QP rows and
bounds per contact pattern, QP 2's Hessian and equality map, contact hulls, effort-row
scales, leg DoF chains), `new_state` allocates the filter state and the sample
scratch, and `bind` packs them with the ``MjData`` buffers of the reference's
`MujocoKinematics` and `InverseDynamicsWrench` into one table (``core_layout.pack``).
"""

from __future__ import annotations

import numpy as np

from . import core_layout as L
from . import native
from .batch import segments

PATTERNS1 = ((True, False), (False, True), (True, True))
PATTERNS2 = ((0,), (1,), (0, 1))


def _f(*shape):
    return np.zeros(shape, dtype=np.float64)


def _i(*shape):
    return np.zeros(shape, dtype=np.int64)


def _ints(x) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.int64).reshape(-1))


def _c(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def build_constants(core) -> None:
    """The constant arrays of ``core`` (a `compiled.CompiledCore`) from its estimator's
    builders: QP rows and bounds per contact pattern, hulls, contact thresholds, config."""
    est, cfg, nt = core.est, core.est.config, core.n_total
    core._rne_ok = est.dynamics is not None and native.rne_matches_inverse(est.dynamics.model)
    q1, q2 = est.qp1, est.qp2
    probs1 = [q1._cache.get(c) or q1._make(c) for c in PATTERNS1]
    core.names1 = [p[0].names for p in probs1]
    core.m1 = m1 = max(len(p[0].lower) for p in probs1)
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
    core._qp1 = (nfeet1, feet1, m1s, a1, lo1, up1, se1, _f(144), _f(12), _f(12), _f(m1),
                 np.zeros(m1, dtype=np.int32), _f(6, 12), _f(rows_e, 12), _i(32))  # fmt: skip
    probs2 = [q2._cache.get(f) or q2._make(f) for f in PATTERNS2]
    core.names2 = [p[0].names for p in probs2]
    core.m2 = m2 = max(len(p[0].lower) for p in probs2)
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
    core._qp2 = (nv2, m2s, p2, a2, lo2, up2, se2, ct2, sc2, lin2, rlen, _f(m2), _f(m2),
                 _f(rmax), _f(nt), _f(nt), _f(m2), np.zeros(m2, dtype=np.int32),
                 _i(32))  # fmt: skip
    kmax = max(len(h[1]) for h in est._hulls)
    hk, hn, ho, hv = _i(2), _f(2, kmax, 2), _f(2, kmax), _f(2, kmax, 2)
    for i, (normals, offsets, verts) in enumerate(est._hulls):
        kk = len(offsets)
        hk[i], hn[i, :kk], ho[i, :kk], hv[i, :kk] = kk, normals, offsets, verts
    core._hull = L.Hull(hk, hn, ho, hv)
    ce = est.contact_estimator
    th = ce.th
    flight = -1.0 if ce.flight_force_n is None else float(ce.flight_force_n)
    pts = _f(2, max(core.counts), 2)  # each foot's points, padded to the longer
    for i, foot in enumerate(ce.points):
        pts[i, : len(foot)] = foot
    core._contact_const = (
        pts, _ints(core.counts),
        np.array([th.on_planned_n, th.off_planned_n, th.on_unplanned_n,
                  th.off_unplanned_n, th.max_height_m, th.touch_height_m, flight,
                  th.off_qp_n, float(th.off_leg_samples),
                  float(th.off_leg_rule == "mean"), float(th.off_leg_mean_share),
                  -1.0 if th.on_max_height_m is None else float(th.on_max_height_m)]),
    )  # fmt: skip
    core.max_flag_h = float(est.max_flag_height_m)
    core.limits = lim = est._limits
    limits = np.array([lim.accelerometer, lim.gyro, lim.joint_pos, lim.joint_vel,
                       lim.joint_effort, lim.orientation_norm_tol, lim.min_dt_s,
                       lim.max_dt_s])  # fmt: skip
    dyn_mode = {"com": 0, "inverse-dynamics": 1, "effort-aware": 2}[cfg.dynamics]
    core._cfg = L.Cfg(
        dyn_mode, int(cfg.contact_source == "estimated"),
        {"filter": 0, "known": 1, "auto": 2}[cfg.orientation_source],
        int(est.dynamics is not None), int(est.effort_rows is not None), *core.counts,
        int(cfg.qp2_mode == "exact"), int(cfg.project_cop_into_hull),
        int(cfg.qp2_fast_path), int(cfg.paper_cop_sign), m1, m2, float(est.robot.mass),
        est.orientation.kp, est.orientation.ki, est.orientation.gravity_norm,
        est.orientation.accel_gate, q1.linear_factor, q1.weight, cfg.ds_com_share_weight,
        cfg.min_force_n, est.kalman.q, est.kalman.r, core.max_flag_h,
        np.ascontiguousarray(est.robot.gravity, dtype=np.float64), limits,
    )  # fmt: skip


def new_state(core) -> dict:
    """Fresh filter state and sample scratch of ``core`` (zeros; `CompiledCore.reset`
    sets the initial values)."""
    nt, est = core.n_total, core.est
    nj = est.n_joints
    er = est.effort_rows
    nl = max(1, max(len(x) for x in er.leg_dofs)) if er is not None else 1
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
            _i(core.m1),
            _i(core.m2),
            -np.ones(2, dtype=np.int64),
        ),  # fmt: skip
        work=L.Work(
            _f(4),
            _f(4),
            _f(9),
            _f(6),
            _f(2, 3),
            _f(2, 3, 3),
            _f(2, 6),
            _f(2),
            _f(2),
            _f(2),
            _i(2),
            _f(4),
            _f(3),
            _f(3),
            _f(3),
            _f(3),
            _f(3),
            _f(4, 3),
            _f(3, 3),
            _f(nj),
            _f(nj),
            _f(nl, 6),
            _f(nl, 6),
            _f(nl),
            _f(nl),
            _f(12, 12),
            _f(12),
            _f(4),
            _f(6, 3),
            _f(3, 3),
            _f(3, 3),
            _f(6, 6),
            _f(6),
            _f(6),
        ),  # fmt: skip
    )


def bind(core) -> None:
    """The table of every array, the ``MjData`` buffers read afresh (after a copy
    the estimator's objects hold new ones)."""
    est = core.est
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
            _f(3, dy.model.nv), _f(6), int(core._rne_ok), _c(dy.model.dof_armature),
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
    st = core._state
    groups = (
        core._cfg, kt, dt, st["dyn"], et,
        L.Contact(*core._contact_const, st["contact"], st["low"], st["win"], st["on_n"]),
        L.QP1(*core._qp1), L.QP2(*core._qp2), core._hull, st["state"], st["work"],
    )  # fmt: skip
    core._groups = groups  # keeps every array of the table alive
    core._table = L.pack(groups)
    core._flags = np.zeros(3, dtype=np.int64)
    core._wf, core._wi = out_widths(core.n_total, core.m1, core.m2)
    # `core_step.run1`'s buffer
    core._w1 = one_width(core.n_total, core.m1, core.m2, core.est.n_joints)
    core._seg1 = segments(1, core.n_total, core.m1, core.m2)
    core._jp_shape = (core.est.n_joints,)  # a `Sample`'s joint_pos shape
    f = core._seg1[0]
    core._views1 = [slice(f[j], f[j + 1]) for j in range(len(f) - 1)]
    core._segs: dict[int, tuple] = {}
    core._dts: dict[int, np.ndarray] = {}


def out_widths(n_total: int, m1: int, m2: int) -> tuple[int, int]:
    """``core_io.out_widths`` (imported on first use: the compiled modules load then)."""
    from .core_io import out_widths as widths

    return widths(n_total, m1, m2)


def one_width(n_total: int, m1: int, m2: int, nj: int) -> int:
    """``core_io.one_width`` (imported on first use, as `out_widths`)."""
    from .core_io import one_width as width

    return width(n_total, m1, m2, nj)
