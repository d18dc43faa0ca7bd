"""The compiled estimator sample: orientation -> wrench target -> kinematics -> (effort
rows, contact estimation) -> QP 1 -> CoP -> QP 2 -> Kalman, over a batch of samples.

The compiled twin of ``ContactForceEstimator.update`` (``pipeline.py``, the readable
reference): the same stages in the same order, the same holds and failure rules, DAQP's
C solver on both QPs (``native.daqp_solve``). Each problem's constant arrays (constraint
rows, bounds, QP 2's Hessian and equality map) come from the reference builders
(``qp.py``), packed per contact pattern by ``compiled.py``; only P, q and the
equality right-hand sides are computed, in ``core_qp.py``.

Reason codes written per sample (``compiled.REASONS`` holds the texts).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .core_contact import contact_flags, lowest_point_heights
from .core_effort import effort_rows, leg_wrenches
from .core_kernels import (
    SC_HAS_LAST,
    SC_KAL_P,
    dynamics_target,
    feet_rel_com,
    forward_kinematics,
    mahony,
    root_quat,
)
from .core_layout import unpack
from .core_qp import qp1_centroidal, qp1_effort, qp1_unconstrained, qp2
from .native import daqp_solve, mju_quat2Mat, mju_rotVecQuat

# reason codes; ``flag`` adds detail: the field index (`FIELDS`) of a bad sample,
# DAQP's exit flag of a failed solve, the notes (`NOTE_*` bits) of an estimate
OK, FLIGHT, NO_ORIENTATION, QP1_FAILED, QP2_FAILED = 0, 1, 4, 5, 6
NON_FINITE, NO_EFFORT, IMPLAUSIBLE, BAD_RESULT = 7, 8, 9, 10
WARNED = (QP1_FAILED, QP2_FAILED, BAD_RESULT)  # the failures the reference warns of
# the fields a sample check names (``sample._ARRAY_FIELDS`` order, then dt_s)
FIELDS = ("accelerometer", "gyro", "joint_pos", "joint_vel", "joint_effort", "orientation",
          "dt_s")  # fmt: skip
F_ORIENT, F_DT = 5, 6
# notes of an estimate: a flagged foot too high above the other, a flagged foot unloaded
NOTE_R_HIGH, NOTE_L_HIGH, NOTE_R_UNLOADED, NOTE_L_UNLOADED = 1, 2, 4, 8
EQ = 5

Inp = namedtuple("Inp", [
    "accel", "gyro", "joint_pos", "joint_vel", "effort", "orient", "contact", "dt",
    "has_vel", "has_eff", "has_ori",
])  # fmt: skip
Out = namedtuple("Out", [
    "corners", "smoothed", "wrench", "cop", "target", "feet_rot", "world", "solve_s", "aux",
    "contact", "found", "code", "flag", "pattern", "act1", "act2",
])  # fmt: skip


def out_widths(n_total: int, m1: int, m2: int) -> tuple[int, int]:
    """Floats and ints per sample of the flat output buffers (see `outputs`);
    ``n_total``: the corners of both feet."""
    return 2 * n_total + 12 + 4 + 6 + 18 + 12 + 1 + 2, 2 + 1 + 1 + 1 + 2 + m1 + m2


@njit(cache=True)
def outputs(out_f, out_i, k, nc, m1, m2):
    """Field views of the flat output buffers, each field one contiguous segment
    (``nc``: the corners of both feet)."""
    sizes_f = (nc, nc, 12, 4, 6, 18, 12, 1, 2)
    a = np.zeros(10, dtype=np.int64)
    for j in range(9):
        a[j + 1] = a[j] + k * sizes_f[j]
    sizes_i = (2, 1, 1, 1, 2, m1, m2)
    b = np.zeros(8, dtype=np.int64)
    for j in range(7):
        b[j + 1] = b[j] + k * sizes_i[j]
    return Out(
        out_f[a[0] : a[1]].reshape(k, nc), out_f[a[1] : a[2]].reshape(k, nc),
        out_f[a[2] : a[3]].reshape(k, 2, 6), out_f[a[3] : a[4]].reshape(k, 4),
        out_f[a[4] : a[5]].reshape(k, 6), out_f[a[5] : a[6]].reshape(k, 2, 3, 3),
        out_f[a[6] : a[7]].reshape(k, 2, 2, 3), out_f[a[7] : a[8]],
        out_f[a[8] : a[9]].reshape(k, 2),
        out_i[b[0] : b[1]].reshape(k, 2), out_i[b[1] : b[2]],
        out_i[b[2] : b[3]], out_i[b[3] : b[4]], out_i[b[4] : b[5]].reshape(k, 2),
        out_i[b[5] : b[6]].reshape(k, m1), out_i[b[6] : b[7]].reshape(k, m2),
    )  # fmt: skip


@njit(cache=True)
def _check_field(v, lim, is_orient, o, i):
    """0 if the values ``v`` are usable, else NON_FINITE or IMPLAUSIBLE (value in
    ``o.aux[i, 0]``): ``Sample.problem`` for one field."""
    for x in v:
        if not math.isfinite(x):
            return NON_FINITE
    if is_orient:
        sq = 0.0
        for x in v:
            sq += x * x
        norm = math.sqrt(sq)
        if abs(norm - 1.0) > lim:
            o.aux[i, 0] = norm
            return IMPLAUSIBLE
        return 0
    big = 0.0
    for x in v:
        big = max(big, abs(x))
    if big > lim:
        o.aux[i, 0] = big
        return IMPLAUSIBLE
    return 0


@njit(cache=True)
def _problem(inp, lim, o, i):
    """Sample ``i`` checked as ``Sample.problem`` does (``lim``: the `InputLimits` in
    `FIELDS` order, then max dt); returns the code (0: usable) and sets ``o.flag[i]``."""
    fields = (inp.accel[i], inp.gyro[i], inp.joint_pos[i], inp.joint_vel[i], inp.effort[i],
              inp.orient[i])  # fmt: skip
    used = (True, True, True, inp.has_vel, inp.has_eff, inp.has_ori)
    for j in range(6):
        if used[j]:
            code = _check_field(fields[j], lim[j], j == F_ORIENT, o, i)
            if code:
                o.flag[i] = j
                return code
    dt = inp.dt[i]
    o.flag[i] = F_DT
    if not math.isfinite(dt):
        return NON_FINITE
    if not lim[F_DT] <= dt <= lim[F_DT + 1]:
        o.aux[i, 0] = dt
        return IMPLAUSIBLE
    o.flag[i] = 0
    return 0


@njit(cache=True)
def _hold(s, o, i, code):
    """Row ``i`` of the outputs: the last estimate, ``found=False``, reason ``code``."""
    o.corners[i] = s.corners
    o.smoothed[i] = s.smoothed
    o.wrench[i] = s.wrench
    o.cop[i] = s.cop
    o.contact[i] = s.contact
    o.target[i] = s.target
    o.feet_rot[i] = s.feet_rot
    o.act1[i] = s.act1
    o.act2[i] = s.act2
    o.pattern[i] = s.pattern
    o.found[i] = 0
    o.code[i] = code
    o.solve_s[i] = 0.0
    _world(o, i)


@njit(cache=True)
def _world(o, i):
    """World-axes force and moment of each foot of row ``i`` (``R_i F_i``, ``R_i M_i``)."""
    for ft in range(2):
        for part in range(2):
            for r in range(3):
                acc = 0.0
                for c in range(3):
                    acc += o.feet_rot[i, ft, r, c] * o.wrench[i, ft, 3 * part + c]
                o.world[i, part, ft, r] = acc


@njit(cache=True)
def _keep(s, o, i):
    """Row ``i`` becomes the last estimate (what a later hold returns)."""
    s.corners[:] = o.corners[i]
    s.smoothed[:] = o.smoothed[i]
    s.wrench[:] = o.wrench[i]
    s.cop[:] = o.cop[i]
    s.contact[:] = o.contact[i]
    s.target[:] = o.target[i]
    s.feet_rot[:] = o.feet_rot[i]
    s.act1[:] = o.act1[i]
    s.act2[:] = o.act2[i]
    s.pattern[:] = o.pattern[i]
    s.sc[SC_HAS_LAST] = 1.0


@njit(cache=True)
def run(t, ftab, accel, gyro, joint_pos, joint_vel, effort, orient, contact, dt, flags,
        out_f, out_i, m1, m2):  # fmt: skip
    """Estimate every sample of the batch (leading axis: samples) into the flat output
    buffers (`outputs`); the core's parameters and state come from the table ``t``."""
    cf, k, dy, dst, e, con, q1, q2, h, s = unpack(t, ftab)
    n_s = dt.shape[0]
    inp = Inp(accel, gyro, joint_pos, joint_vel, effort, orient, contact, dt,
              flags[0] != 0, flags[1] != 0, flags[2] != 0)  # fmt: skip
    nc = cf.n_r + cf.n_l  # corners of both feet, the right foot's first
    o = outputs(out_f, out_i, n_s, nc, m1, m2)
    quat = np.empty(4)
    root_q = np.empty(4)
    rot9 = np.empty(9)
    id_target = np.zeros(6)
    fp, fr = np.zeros((2, 3)), np.zeros((2, 3, 3))
    leg = np.zeros((2, 6))
    lfz, loaded_fz = np.zeros(2), np.zeros(2)
    cflag = np.zeros(2, dtype=np.int64)
    heights = np.zeros(2)
    for i in range(n_s):
        o.flag[i] = 0
        o.aux[i, 0], o.aux[i, 1] = 0.0, 0.0
        bad = _problem(inp, cf.limits, o, i)
        if bad:
            _hold(s, o, i, bad)
            continue
        if cf.dyn_mode == 2 and not inp.has_eff:
            _hold(s, o, i, NO_EFFORT)
            continue
        dt = inp.dt[i]
        known = cf.orient_src == 1 or (cf.orient_src == 2 and inp.has_ori)
        if known:
            if not inp.has_ori:
                _hold(s, o, i, NO_ORIENTATION)
                continue
            nrm = 0.0
            for j in range(4):
                nrm += inp.orient[i, j] * inp.orient[i, j]
            nrm = math.sqrt(nrm)
            if nrm < 1e-9:
                _hold(s, o, i, NO_ORIENTATION)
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
            root_quat(k, quat, jp, root_q)
        else:
            forward_kinematics(k, quat, jp, root_q, fp, fr)
        if cf.has_dyn:
            mju_quat2Mat(rot9.ctypes.data, quat.ctypes.data)
            dynamics_target(dy, k, s.sc, dst, root_q, rot9.reshape(3, 3), inp.gyro[i],
                            inp.accel[i], jp, inp.joint_vel[i], inp.has_vel, dt, cf.gravity,
                            id_target)  # fmt: skip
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
            tgt[:] = id_target
        rows = cf.has_effort != 0 and inp.has_eff
        if rows:
            effort_rows(e, dy, k, inp.effort[i], e.g, e.b)
        lowest_point_heights(con.points, con.npts, fp, fr, heights)
        c0, c1 = inp.contact[i, 0] != 0, inp.contact[i, 1] != 0
        if cf.contact_est:
            if rows:
                leg_wrenches(e, e.g, e.b, leg)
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
        o.feet_rot[i] = fr
        wr, cop, cor = o.wrench[i], o.cop[i], o.corners[i]
        wr[:, :] = 0.0
        cop[:] = 0.0
        cor[:] = 0.0
        o.act1[i, :] = 0
        o.act2[i, :] = 0
        o.pattern[i, 0], o.pattern[i, 1] = -1, -1
        code, solve_s = OK, 0.0
        if not (c0 or c1):
            code = FLIGHT
        else:
            p = 2 if (c0 and c1) else (0 if c0 else 1)
            if cf.dyn_mode == 2:
                nv = qp1_effort(cf, q1, p, e.g, e.b)
            else:
                nv = qp1_centroidal(cf, q1, p, fp, fr, tgt, (c0, c1))
            m = q1.m[p]
            if qp1_unconstrained(q1, p, nv, m):  # no row binds: DAQP's answer, no call
                flag = 1
            else:
                flag, t = daqp_solve(q1.buf, q1.p, q1.q, q1.a[p], q1.upper[p], q1.lower[p],
                                     q1.sense[p], q1.ws, q1.x, q1.lam, nv, m, 0)  # fmt: skip
                solve_s += t
            if flag <= 0:
                _hold(s, o, i, QP1_FAILED)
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
                wr[:, :] = 0.0
                c0, c1 = False, False
            else:
                flag, t = qp2(cf, q2, h, s, o, i, wr, cop, loaded[0], loaded[1])
                solve_s += t
                if flag <= 0:
                    _hold(s, o, i, QP2_FAILED)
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
            _hold(s, o, i, BAD_RESULT)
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
        o.smoothed[i] = s.kal_x
        o.found[i] = 1
        o.code[i] = code
        o.flag[i] = 0 if code == FLIGHT else notes
        o.solve_s[i] = solve_s
        _world(o, i)
        _keep(s, o, i)


@njit(cache=True)
def run1(t, ftab, accel, gyro, joint_pos, joint_vel, effort, orient, contact, dt_s, has, out_f,
         out_i, m1, m2):  # fmt: skip
    """`run` on one sample given as 1-D arrays (the `Sample` fields), contact (2,) bool,
    ``dt_s`` a float and ``has`` the bits of the optional fields (1: joint_vel, 2:
    joint_effort, 4: orientation): the single-sample entry point, which builds the
    (1, ...) batch in compiled code. Returns the reason code if the estimate is found
    with no notes (OK or FLIGHT), -1 for any other outcome (the caller reads the
    outputs), -2 if an optional array's length differs from ``joint_pos``'s (nothing
    was run)."""
    nj = joint_pos.size
    if joint_vel.size != nj or effort.size != nj or accel.size != 3 or gyro.size != 3:
        return -2
    if (has >> 2) & 1 and orient.size != 4:
        return -2
    con = np.empty((1, 2), dtype=np.int64)
    con[0, 0], con[0, 1] = contact[0], contact[1]
    dt = np.empty(1)
    dt[0] = dt_s
    flags = np.empty(3, dtype=np.int64)
    flags[0], flags[1], flags[2] = has & 1, (has >> 1) & 1, (has >> 2) & 1
    no = orient.size
    run(t, ftab, np.ascontiguousarray(accel).reshape(1, 3),
        np.ascontiguousarray(gyro).reshape(1, 3), np.ascontiguousarray(joint_pos).reshape(1, nj),
        np.ascontiguousarray(joint_vel).reshape(1, nj),
        np.ascontiguousarray(effort).reshape(1, nj), np.ascontiguousarray(orient).reshape(1, no),
        con, dt, flags, out_f, out_i, m1, m2)  # fmt: skip
    # int outputs of one sample: contact (2), found, code, flag, ...
    code = out_i[3]
    return code if code <= FLIGHT and out_i[4] == 0 else -1  # (OK = 0, FLIGHT = 1)
