"""The compiled estimator sample: orientation -> wrench target -> kinematics -> (effort
rows, contact estimation) -> QP 1 -> CoP -> QP 2 -> Kalman, over a batch of samples.

The compiled twin of ``ContactForceEstimator.update`` (``pipeline.py``, the readable
reference): the same stages in the same order, the same holds and failure rules, DAQP's
C solver on both QPs (``native.daqp_solve``). Each problem's constant arrays (constraint
rows, bounds, QP 2's Hessian and equality map) come from the reference builders
(``qp.py``), packed per contact pattern by ``compiled.py``; only P, q and the
equality right-hand sides are computed, in ``core_qp.py``.

Reason codes written per sample and the per-call inputs and outputs: ``core_io.py``
(its names are importable from here). Nothing is allocated in the sample loop: the
scratch is the table's ``Work`` group (``core_layout.py``).

The two entry points, `run` and `run1`, are compiled without numba's runtime (NRT,
``_nrt=False``), and every kernel they call inherits that (numba compiles a callee
with its caller's NRT flag unless the callee sets its own). With NRT each array
argument was wrapped in a fresh reference-counted record when unboxed (a ``malloc``
and ``free`` per array per call), and every pass of an array between compiled
functions called ``NRT_incref``/``NRT_decref`` (~600 calls a sample, most on borrowed
views, atomic on the rest); without it neither is emitted. What needs NRT says so
itself: the view makers (``core_views``, ``numba.carray``), `unpack`, the batch views
of ``core_io`` and the LAPACK fallbacks of ``core_effort``. Code compiled without NRT
cannot allocate: a slice assignment from an array (its overlap guard copies) or a
new array fails to compile, so the kernels copy with loops (``core_views.copy1``..).
"""

from __future__ import annotations

import math

from numba import njit

from .core_contact import contact_flags, lowest_point_heights
from .core_effort import effort_rows, leg_wrenches
from .core_io import (  # noqa: F401  (the codes and layout, re-exported)
    BAD_RESULT,
    EQ,
    F_DT,
    F_ORIENT,
    FIELDS,
    FLIGHT,
    IMPLAUSIBLE,
    NO_EFFORT,
    NO_ORIENTATION,
    NON_FINITE,
    NOTE_L_HIGH,
    NOTE_L_UNLOADED,
    NOTE_R_HIGH,
    NOTE_R_UNLOADED,
    OK,
    QP1_FAILED,
    QP2_FAILED,
    WARNED,
    Inp,
    Out,
    hold,
    inputs,
    keep,
    one_scratch,
    out_widths,
    outputs,
    problem,
    world,
)
from .core_kernels import (
    SC_HAS_LAST,
    SC_KAL_P,
    dynamics_target,
    feet_rel_com,
    forward_kinematics,
    mahony,
    root_quat,
)
from .core_layout import CFG_M1, KIN_NJ, parts, unpack
from .core_qp import qp1_centroidal, qp1_effort, qp1_unconstrained, qp2
from .core_views import copy1, copy3, fill1, fill2, view_f, view_i
from .native import daqp_solve, mju_quat2Mat, mju_rotVecQuat


@njit(cache=True, _nrt=False)
def run(t, accel, gyro, joint_pos, joint_vel, effort, orient, contact, dt, flags, out_f,
        out_i):  # fmt: skip
    """Estimate every sample of the batch (leading axis: samples) into the flat output
    buffers (`outputs`); the core's parameters and state come from the table ``t``.
    Returns the number of samples not found (held)."""
    cf, k, dy, dst, e, con, q1, q2, h, s, w = unpack(t)
    pt = parts(cf, k, dy, e, q1, w)  # what the kernels below read
    n_s = dt.shape[0]
    inp = inputs(accel, gyro, joint_pos, joint_vel, effort, orient, contact, dt, flags)
    nc = cf.n_r + cf.n_l  # corners of both feet, the right foot's first
    o = outputs(out_f, out_i, n_s, nc, cf.m1, cf.m2)
    quat, root_q, rot9, id_target = w.quat, w.root_q, w.rot9, w.id_target
    fp, fr, leg = w.fp, w.fr, w.leg
    lfz, loaded_fz, cflag, heights = w.lfz, w.loaded_fz, w.cflag, w.heights
    # zeros at the start of each call, as fresh arrays were: ``leg`` is read unwritten
    # when no effort rows are built; the others are written before they are read
    id_target[:] = 0.0
    fp[:, :] = 0.0
    fr[:, :, :] = 0.0
    leg[:, :] = 0.0
    lfz[:] = 0.0
    loaded_fz[:] = 0.0
    cflag[:] = 0
    heights[:] = 0.0
    for i in range(n_s):
        o.flag[i] = 0
        o.aux[i, 0], o.aux[i, 1] = 0.0, 0.0
        bad = problem(inp, cf.limits, o.flag, o.aux, i)
        if bad:
            hold(s, o, i, bad)
            continue
        if cf.dyn_mode == 2 and not inp.has_eff:
            hold(s, o, i, NO_EFFORT)
            continue
        dt = inp.dt[i]
        known = cf.orient_src == 1 or (cf.orient_src == 2 and inp.has_ori)
        if known:
            if not inp.has_ori:
                hold(s, o, i, NO_ORIENTATION)
                continue
            nrm = 0.0
            for j in range(4):
                nrm += inp.orient[i, j] * inp.orient[i, j]
            nrm = math.sqrt(nrm)
            if nrm < 1e-9:
                hold(s, o, i, NO_ORIENTATION)
                continue
            for j in range(4):
                quat[j] = inp.orient[i, j] / nrm
        else:
            mahony(s.sc, cf.kp, cf.ki, cf.g_norm, cf.gate, inp.gyro[i], inp.accel[i], dt, quat)
        jp = inp.joint_pos[i]
        # with the IMU on the root, mj_inverse computes the kinematics of this pose in
        # the dynamics' MjData: the foot poses are read there (the same model and
        # pose as the kinematics' own, which is then left alone)
        shared = cf.has_dyn and k.imu_on_root
        if shared:
            root_quat(k, quat, jp, root_q, w.rel)
        else:
            forward_kinematics(k, quat, jp, root_q, fp, fr, w.rel)
        if cf.has_dyn:
            mju_quat2Mat(rot9.ctypes.data, quat.ctypes.data)
            dynamics_target(dy, pt.kd, s.sc, dst, root_q, rot9.reshape(3, 3), inp.gyro[i],
                            inp.accel[i], jp, inp.joint_vel[i], inp.has_vel, dt, cf.gravity,
                            id_target, pt.wd)  # fmt: skip
        if shared:
            feet_rel_com(dy.xpos, dy.xmat, dy.site_xpos, dy.site_xmat, dy.subtree_com, k, fp,
                         fr)  # fmt: skip
        tgt = o.target[i]
        if cf.dyn_mode == 0:
            mju_rotVecQuat(tgt.ctypes.data, inp.accel[i].ctypes.data, quat.ctypes.data)
            for j in range(3):
                tgt[j] *= cf.mass
                tgt[3 + j] = 0.0
        else:
            copy1(tgt, id_target)
        rows = cf.has_effort != 0 and inp.has_eff
        if rows:
            effort_rows(e, pt.dye, pt.kf, inp.effort[i], e.g, e.b, pt.we)
        lowest_point_heights(con.points, con.npts, fp, fr, heights)
        c0, c1 = inp.contact[i, 0] != 0, inp.contact[i, 1] != 0
        if cf.contact_est:
            if rows:
                leg_wrenches(pt.legs, e.g, e.b, leg, pt.we)
            lfz[0], lfz[1] = leg[0, 2], leg[1, 2]
            ground = math.sqrt(tgt[0] * tgt[0] + tgt[1] * tgt[1] + tgt[2] * tgt[2])
            loaded_fz[0], loaded_fz[1] = s.wrench[0, 2], s.wrench[1, 2]
            has_loaded = cf.dyn_mode == 2 and s.sc[SC_HAS_LAST] != 0.0
            contact_flags(con, s.sc, lfz, rows, heights, inp.contact[i], ground, loaded_fz,
                          has_loaded, cflag)  # fmt: skip
            c0, c1 = cflag[0] != 0, cflag[1] != 0
        notes = 0
        if c0 and heights[0] > cf.max_flag_h:  # flags against the kinematics
            c0 = False
            notes |= NOTE_R_HIGH
        if c1 and heights[1] > cf.max_flag_h:
            c1 = False
            notes |= NOTE_L_HIGH
        o.aux[i, 0], o.aux[i, 1] = heights[0], heights[1]
        copy3(o.feet_rot[i], fr)
        wr, cop, cor = o.wrench[i], o.cop[i], o.corners[i]
        fill2(wr, 0.0)
        fill1(cop, 0.0)
        fill1(cor, 0.0)
        fill1(o.act1[i], 0)
        fill1(o.act2[i], 0)
        o.pattern[i, 0], o.pattern[i, 1] = -1, -1
        code, solve_s = OK, 0.0
        if not (c0 or c1):
            code = FLIGHT
        else:
            p = 2 if (c0 and c1) else (0 if c0 else 1)
            if cf.dyn_mode == 2:
                nv = qp1_effort(pt.cq1, pt.q1r, p, e.g, e.b)
            else:
                nv = qp1_centroidal(pt.cq1, pt.q1r, p, fp, fr, tgt, (c0, c1), w.share)
            m = q1.m[p]
            if qp1_unconstrained(pt.q1c, p, nv, m, w.chol):  # no row binds: DAQP's answer, no call
                flag = 1
            else:
                flag, t = daqp_solve(q1.buf, q1.p, q1.q, q1.a[p], q1.upper[p], q1.lower[p],
                                     q1.sense[p], q1.ws, q1.x, q1.lam, nv, m, 0)  # fmt: skip
                solve_s += t
            if flag <= 0:
                hold(s, o, i, QP1_FAILED)
                o.flag[i] = flag
                continue
            for j in range(m):
                o.act1[i, j] = q1.lam[j] != 0.0 and q1.sense[p, j] != EQ
            o.pattern[i, 0] = p
            loaded = (False, False)
            for kk in range(q1.nfeet[p]):
                ft = q1.feet[p, kk]
                if not (c0 if ft == 0 else c1):
                    continue
                for j in range(6):
                    wr[ft, j] = q1.x[6 * kk + j]
                fz = wr[ft, 2]
                if abs(fz) <= cf.min_force:
                    notes |= NOTE_R_UNLOADED if ft == 0 else NOTE_L_UNLOADED
                    continue
                if cf.paper_cop_sign:
                    cop[2 * ft], cop[2 * ft + 1] = wr[ft, 4] / fz, -wr[ft, 3] / fz
                else:
                    cop[2 * ft], cop[2 * ft + 1] = -wr[ft, 4] / fz, wr[ft, 3] / fz
                loaded = (True, loaded[1]) if ft == 0 else (loaded[0], True)
            if not (loaded[0] or loaded[1]):  # every flagged foot unloaded: flight
                code = FLIGHT
                fill2(wr, 0.0)
                c0, c1 = False, False
            else:
                flag, t = qp2(pt.cq2, q2, h, cor, o.act2[i], o.pattern[i], wr, cop, loaded[0],
                              loaded[1], w.cp)  # fmt: skip
                solve_s += t
                if flag <= 0:
                    hold(s, o, i, QP2_FAILED)
                    o.flag[i] = flag
                    continue
        o.contact[i, 0], o.contact[i, 1] = c0, c1
        # the result must be finite (``pipeline``: the same sums, in the same order)
        total = 0.0
        for j in range(nc):
            total += cor[j]
        t2 = 0.0
        for j in range(6):
            t2 += tgt[j]
        t3 = 0.0
        for j in range(4):
            t3 += cop[j]
        if not math.isfinite(total + t2 + t3):
            hold(s, o, i, BAD_RESULT)
            continue
        # Kalman smoother (``kalman.CornerKalman``): one variance for every corner
        pm = s.sc[SC_KAL_P] + cf.kal_q
        if pm == math.inf:  # no prior (P0 = inf): the measurement is the state
            for j in range(nc):
                s.kal_x[j] = cor[j]
            s.sc[SC_KAL_P] = cf.kal_r
        else:
            kg = pm / (pm + cf.kal_r)
            for j in range(nc):
                s.kal_x[j] += kg * (cor[j] - s.kal_x[j])
            s.sc[SC_KAL_P] = (1.0 - kg) * pm
        copy1(o.smoothed[i], s.kal_x)
        o.found[i] = 1
        o.code[i] = code
        o.flag[i] = 0 if code == FLIGHT else notes
        o.solve_s[i] = solve_s
        world(o, i)
        keep(s, o, i)
    failures = 0
    for i in range(n_s):
        failures += o.found[i] == 0
    return failures


@njit(cache=True, _nrt=False)
def run1(t, accel, gyro, joint_pos, joint_vel, effort, orient, contact, dt_s, has, out):
    """`run` on one sample given as 1-D arrays (the `Sample` fields), contact (2,) bool,
    ``dt_s`` a float and ``has`` the bits of the optional fields (1: joint_vel, 2:
    joint_effort, 4: orientation): the single-sample entry point. ``out`` is one
    float64 buffer (``core_io.one_width``): the float outputs, the int outputs (int64
    words), then the (1, ...) inputs `run` takes, the sample's arrays copied in
    (strided or not: nothing is allocated here). Returns the reason code if the
    estimate is found with no notes (OK or FLIGHT), -1 for any other outcome (the
    caller reads the outputs), -2 if an array's length differs from what the core
    reads (nothing was run)."""
    nj = t[KIN_NJ, 2]
    if (joint_pos.size != nj or joint_vel.size != nj or effort.size != nj
            or accel.size != 3 or gyro.size != 3):  # fmt: skip
        return -2
    if (has >> 2) & 1 and orient.size != 4:
        return -2
    wi = 7 + t[CFG_M1, 2] + t[CFG_M1 + 1, 2]  # ``out_widths``' ints (m1, m2: `Cfg`)
    wf = out.size - wi - one_scratch(nj)
    a = out.ctypes.data
    out_f, out_i = view_f(a, (wf,)), view_i(a + 8 * wf, (wi,))
    b = a + 8 * (wf + wi)
    con, flags, dt = view_i(b, (1, 2)), view_i(b + 16, (3,)), view_f(b + 40, (1,))
    con[0, 0], con[0, 1] = contact[0], contact[1]
    dt[0] = dt_s
    flags[0], flags[1], flags[2] = has & 1, (has >> 1) & 1, (has >> 2) & 1
    b += 48  # the sample's arrays as (1, n) rows
    ac, gy, ori = view_f(b, (1, 3)), view_f(b + 24, (1, 3)), view_f(b + 48, (1, orient.size))
    jp, jv = view_f(b + 80, (1, nj)), view_f(b + 80 + 8 * nj, (1, nj))
    ef = view_f(b + 80 + 16 * nj, (1, nj))
    for j in range(3):
        ac[0, j], gy[0, j] = accel[j], gyro[j]
    for j in range(orient.size):
        ori[0, j] = orient[j]
    for j in range(nj):
        jp[0, j], jv[0, j], ef[0, j] = joint_pos[j], joint_vel[j], effort[j]
    run(t, ac, gy, jp, jv, ef, ori, con, dt, flags, out_f, out_i)
    # int outputs of one sample: contact (2), found, code, flag, ...
    code = out_i[3]
    return code if code <= FLIGHT and out_i[4] == 0 else -1  # (OK = 0, FLIGHT = 1)
