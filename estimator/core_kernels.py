"""Compiled (numba) per-sample kernels of the estimator's stages.

Each function here is the compiled twin of one stage of the Python reference, line
for line: `mahony` of ``orientation.MahonyFilter.update``, `forward_kinematics` of
``kinematics.MujocoKinematics.forward``, `dynamics_target` of
``dynamics.InverseDynamicsWrench.target``, `effort_rows` and `leg_wrenches` of
``effort.EffortRows``, `contact_flags` of ``contact.ContactEstimator``. They work on
plain arrays (the parameter and state tuples built by ``compiled.py``) and call
MuJoCo's C functions on the Python objects' ``MjData`` (``native.py``), so the
reference objects' ``MjData`` hold the same kinematics after a compiled sample.
Legs are chains of any length: every DoF list is an index array.

Scalars of the filters' state live in one float array ``sc`` (indices below).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .native import (
    mj_comPos,
    mj_comVel,
    mj_inverse,
    mj_jac,
    mj_jacSite,
    mj_kinematics,
    mj_objectAcceleration,
    mj_rnePostConstraint,
    mju_mat2Quat,
    mju_mulQuat,
    mju_negQuat,
)

# indices into the scalar state array
SC_Q = 0  # 4: Mahony quaternion
SC_BIAS = 4  # 3: Mahony gyro bias
SC_INIT = 7  # Mahony initialised
SC_KAL_P = 8  # Kalman variance
SC_DYN_FRESH = 9  # differentiation history empty
SC_CON_FRESH = 10  # contact estimator not started
N_SC = 11
_OBJ_SITE = 6  # mjOBJ_SITE


@njit(cache=True)
def mahony(sc, kp, ki, g_norm, gate, gyro, accel, dt, quat):
    """Mahony filter step on ``sc``; writes ``quat`` (4,) world <- IMU."""
    ax, ay, az = accel[0], accel[1], accel[2]
    an = math.sqrt(ax * ax + ay * ay + az * az)
    if sc[SC_INIT] == 0.0:
        sc[SC_INIT] = 1.0
        _tilt(ax, ay, az, an, sc)
        for j in range(4):
            quat[j] = sc[SC_Q + j]
        return
    w, x, y, z = sc[0], sc[1], sc[2], sc[3]
    gx, gy, gz = gyro[0], gyro[1], gyro[2]
    if an > 0 and abs(an / g_norm - 1.0) < gate:
        ax, ay, az = ax / an, ay / an, az / an
        vx = 2 * (x * z - w * y)
        vy = 2 * (y * z + w * x)
        vz = 1 - 2 * (x * x + y * y)
        ex, ey, ez = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx
        sc[4] += ki * ex * dt
        sc[5] += ki * ey * dt
        sc[6] += ki * ez * dt
        gx += kp * ex + sc[4]
        gy += kp * ey + sc[5]
        gz += kp * ez + sc[6]
    else:
        gx, gy, gz = gx + sc[4], gy + sc[5], gz + sc[6]
    th = math.sqrt(gx * gx + gy * gy + gz * gz) * dt
    if th > 1e-12:
        s = math.sin(th / 2) / (th / dt)
        c = math.cos(th / 2)
        dx, dy, dz = gx * s, gy * s, gz * s
    else:
        c, dx, dy, dz = 1.0, 0.5 * gx * dt, 0.5 * gy * dt, 0.5 * gz * dt
    qw = w * c - x * dx - y * dy - z * dz
    qx = w * dx + x * c + y * dz - z * dy
    qy = w * dy - x * dz + y * c + z * dx
    qz = w * dz + x * dy - y * dx + z * c
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    sc[0], sc[1], sc[2], sc[3] = qw / n, qx / n, qy / n, qz / n
    for j in range(4):
        quat[j] = sc[j]


@njit(cache=True)
def _tilt(ax, ay, az, an, sc):
    sc[0], sc[1], sc[2], sc[3] = 1.0, 0.0, 0.0, 0.0
    if an <= 0:
        return
    ux, uy, uz = ax / an, ay / an, az / an
    kx, ky = uy, -ux
    s = math.sqrt(kx * kx + ky * ky)
    if s < 1e-12:
        if uz <= 0:
            sc[0], sc[1] = 0.0, 1.0
        return
    ang = math.atan2(s, uz)
    h = math.sin(ang / 2) / s
    sc[0], sc[1], sc[2], sc[3] = math.cos(ang / 2), kx * h, ky * h, 0.0


@njit(cache=True)
def lowpass(y, x, cutoff, dt):
    """``y += a (x - y)``, ``a = 1 - exp(-2 pi f_c dt)`` (``y = x`` for f_c <= 0)."""
    if cutoff <= 0:
        y[:] = x
    else:
        a = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
        for j in range(y.shape[0]):
            y[j] += a * (x[j] - y[j])


@njit(cache=True)
def root_quat(k, imu_quat, joint_pos, out):
    """World <- root quaternion from the IMU's (kinematics of the IMU chain if needed)."""
    if k.imu_on_root:
        mju_mulQuat(out.ctypes.data, imu_quat.ctypes.data, k.root_from_imu_conj.ctypes.data)
        return
    a = k.root_qposadr
    k.qpos[a + 3], k.qpos[a + 4], k.qpos[a + 5], k.qpos[a + 6] = 1.0, 0.0, 0.0, 0.0
    for j in range(joint_pos.shape[0]):
        k.qpos[k.joint_qposadr[j]] = joint_pos[j]
    mj_kinematics(k.m, k.d)
    rel = np.empty(4)
    mju_mat2Quat(rel.ctypes.data, k.site_xmat[k.imu_site].ctypes.data)
    mju_negQuat(rel.ctypes.data, rel.ctypes.data)
    mju_mulQuat(out.ctypes.data, imu_quat.ctypes.data, rel.ctypes.data)


@njit(cache=True)
def foot_frames(xpos, xmat, site_xpos, site_xmat, k, pos, rot):
    """Foot-frame origins ``pos`` (2,3) and rotations ``rot`` (2,3,3) of an MjData."""
    for i in range(2):
        s = k.foot_site_ids[i]
        if s >= 0:
            for r in range(3):
                pos[i, r] = site_xpos[s, r]
                for c in range(3):
                    rot[i, r, c] = site_xmat[s, 3 * r + c]
        else:
            b = k.foot_body_ids[i]
            for r in range(3):
                acc = xpos[b, r]
                for c in range(3):
                    acc += xmat[b, 3 * r + c] * k.foot_pos_in_body[i, c]
                pos[i, r] = acc
                for c in range(3):
                    v = 0.0
                    for j in range(3):
                        v += xmat[b, 3 * r + j] * k.foot_rot_in_body[i, j, c]
                    rot[i, r, c] = v


@njit(cache=True)
def forward_kinematics(k, imu_quat, joint_pos, root_q, feet_pos_rel_com, feet_rot):
    """Foot poses relative to the CoM (world axes); ``root_q`` (4,) receives the root
    quaternion."""
    root_quat(k, imu_quat, joint_pos, root_q)
    a = k.root_qposadr
    for j in range(4):
        k.qpos[a + 3 + j] = root_q[j]
    for j in range(joint_pos.shape[0]):
        k.qpos[k.joint_qposadr[j]] = joint_pos[j]
    mj_kinematics(k.m, k.d)
    mj_comPos(k.m, k.d)
    foot_frames(k.xpos, k.xmat, k.site_xpos, k.site_xmat, k, feet_pos_rel_com, feet_rot)
    for i in range(2):
        for r in range(3):
            feet_pos_rel_com[i, r] -= k.subtree_com[k.root_body, r]


@njit(cache=True)
def _free_joint_wrench(qfrc, v, r_root, com, out):
    fx, fy, fz = qfrc[v], qfrc[v + 1], qfrc[v + 2]
    m = np.zeros(3)
    for r in range(3):
        m[r] = r_root[r, 0] * qfrc[v + 3] + r_root[r, 1] * qfrc[v + 4] + r_root[r, 2] * qfrc[v + 5]
    cx, cy, cz = com[0], com[1], com[2]
    out[0], out[1], out[2] = fx, fy, fz
    out[3] = m[0] - (cy * fz - cz * fy)
    out[4] = m[1] - (cz * fx - cx * fz)
    out[5] = m[2] - (cx * fy - cy * fx)


@njit(cache=True)
def dynamics_target(dy, k, sc, st, root_q, imu_rot, gyro, accel, joint_pos, joint_vel,
                    has_vel, dt, gravity, out):  # fmt: skip
    """Inverse-dynamics ground wrench ``out`` (6,) (force world, moment about the CoM);
    ``root_q``: this sample's world <- root quaternion (from `forward_kinematics`)."""
    n = joint_pos.shape[0]
    qd = np.empty(n)
    fresh = sc[SC_DYN_FRESH] != 0.0
    for j in range(n):
        if has_vel:
            qd[j] = joint_vel[j]
        elif fresh:
            qd[j] = 0.0
        else:
            qd[j] = (joint_pos[j] - st.prev_q[j]) / dt
    v = dy.root_dofadr
    w_body = np.zeros(3)
    if k.imu_on_root:
        w_body[:] = dy.r_root_imu @ gyro
    else:  # pose of the sample into the dynamics' MjData, then the IMU chain's share
        a = dy.root_qposadr
        for j in range(4):
            dy.qpos[a + 3 + j] = root_q[j]
        for j in range(n):
            dy.qpos[dy.joint_qposadr[j]] = joint_pos[j]
        mj_kinematics(dy.m, dy.d)
        mj_comPos(dy.m, dy.d)
        mj_jacSite(dy.m, dy.d, dy.jacp.ctypes.data, dy.jacr.ctypes.data, k.imu_site)
        w_world = imu_rot @ gyro
        for r in range(3):
            for j in range(n):
                w_world[r] -= dy.jacr[r, dy.joint_dofadr[j]] * qd[j]
        xm = dy.xmat[k.root_body]
        for c in range(3):
            w_body[c] = xm[c] * w_world[0] + xm[3 + c] * w_world[1] + xm[6 + c] * w_world[2]
    if fresh:
        sc[SC_DYN_FRESH] = 0.0
    else:
        lowpass(st.qdd, (qd - st.prev_qd) / dt, dy.qdd_cutoff, dt)
        lowpass(st.alpha, (w_body - st.prev_w) / dt, dy.alpha_cutoff, dt)
    st.prev_q[:] = joint_pos
    st.prev_qd[:] = qd
    st.prev_w[:] = w_body
    qvel, qacc, jd = dy.qvel, dy.qacc, dy.joint_dofadr
    if not k.imu_on_root:
        for j in range(3):
            qvel[v + j] = 0.0
            qvel[v + 3 + j] = w_body[j]
            qacc[v + j] = 0.0
            qacc[v + 3 + j] = st.alpha[j]
        for j in range(n):
            qvel[jd[j]] = qd[j]
            qacc[jd[j]] = st.qdd[j]
        mj_comVel(dy.m, dy.d)
        mj_rnePostConstraint(dy.m, dy.d)
        mj_objectAcceleration(dy.m, dy.d, _OBJ_SITE, k.imu_site, dy.acc6.ctypes.data, 0)
        ia = imu_rot @ accel
        for j in range(3):
            qacc[v + j] = ia[j] - dy.acc6[3 + j]
        mj_inverse(dy.m, dy.d)
        r_root = dy.xmat[k.root_body].reshape(3, 3)
        _free_joint_wrench(dy.qfrc, v, r_root, dy.subtree_com[k.root_body], out)
        return
    a = dy.root_qposadr
    for j in range(4):  # root_q = imu_quat * conj(root <- IMU), as the reference
        dy.qpos[a + 3 + j] = root_q[j]
    for j in range(n):
        dy.qpos[dy.joint_qposadr[j]] = joint_pos[j]
    for j in range(3):
        qvel[v + 3 + j] = w_body[j]
    for j in range(n):
        qvel[jd[j]] = qd[j]
    r_root = imu_rot @ dy.r_root_imu.T
    wx, wy, wz = r_root @ w_body
    ax, ay, az = r_root @ st.alpha
    rx, ry, rz = r_root @ dy.imu_pos_in_root
    ux, uy, uz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
    gx, gy, gz = imu_rot @ accel + gravity
    qacc[v] = gx - (ay * rz - az * ry) - (wy * uz - wz * uy)
    qacc[v + 1] = gy - (az * rx - ax * rz) - (wz * ux - wx * uz)
    qacc[v + 2] = gz - (ax * ry - ay * rx) - (wx * uy - wy * ux)
    for j in range(3):
        qacc[v + 3 + j] = st.alpha[j]
    for j in range(n):
        qacc[jd[j]] = st.qdd[j]
    mj_inverse(dy.m, dy.d)
    _free_joint_wrench(dy.qfrc, v, r_root, dy.subtree_com[k.root_body], out)


@njit(cache=True)
def effort_rows(e, dy, k, effort, g, b):
    """Weighted rows ``g`` (2, m, 6), ``b`` (m,) of ``effort.EffortRows.build``."""
    nv = e.nv
    foot_frames(dy.xpos, dy.xmat, dy.site_xpos, dy.site_xmat, k, e.feet_pos, e.feet_rot)
    for i in range(2):
        s = k.foot_site_ids[i]
        if s >= 0:
            mj_jacSite(dy.m, dy.d, e.jacp.ctypes.data, e.jacr.ctypes.data, s)
        else:
            mj_jac(dy.m, dy.d, e.jacp.ctypes.data, e.jacr.ctypes.data,
                   e.feet_pos[i].ctypes.data, k.foot_body_ids[i])  # fmt: skip
        for d in range(nv):
            sd = e.row_scale[d]
            for c in range(3):
                vp, vr = 0.0, 0.0
                for r in range(3):
                    vp += e.jacp[r, d] * e.feet_rot[i, r, c]
                    vr += e.jacr[r, d] * e.feet_rot[i, r, c]
                g[i, d, c] = vp * sd
                g[i, d, 3 + c] = vr * sd
    for d in range(nv):
        b[d] = dy.qfrc[d]
    for j in range(e.joint_dofs.shape[0]):
        b[e.joint_dofs[j]] -= effort[j]
    for d in range(nv):
        b[d] *= e.row_scale[d]
    for i in range(2):
        kk = e.prior_k[i]
        if kk:
            nl = e.leg_n[i]
            a = np.empty((nl, 6))
            for r in range(nl):
                a[r] = g[i, e.leg_dofs[i, r]]
            r0 = e.prior_r0[i]
            if not np.isfinite(a).all():
                g[i, r0 : r0 + kk] = np.nan
                continue
            vt = np.linalg.svd(a)[2]
            for r in range(kk):
                for c in range(6):
                    g[i, r0 + r, c] = e.prior_scale[i] * vt[6 - kk + r, c]
    if e.ext_sigma > 0:
        _eliminate_external_force(e, dy, k, g, b)


@njit(cache=True)
def sym3_eig(a, v):
    """Eigen-decomposition of the symmetric (3, 3) ``a`` by cyclic Jacobi rotations:
    ``a`` becomes diagonal (the eigenvalues), ``v``'s columns the eigenvectors."""
    for r in range(3):
        for c in range(3):
            v[r, c] = 1.0 if r == c else 0.0
    for _ in range(20):
        off = abs(a[0, 1]) + abs(a[0, 2]) + abs(a[1, 2])
        if off <= 1e-18 * (abs(a[0, 0]) + abs(a[1, 1]) + abs(a[2, 2])) or off == 0.0:
            return
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = a[p, q]
            if apq == 0.0:
                continue
            theta = (a[q, q] - a[p, p]) / (2.0 * apq)
            if abs(theta) > 1e150:
                t = 0.5 / theta
            else:
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):
                akp, akq = a[k, p], a[k, q]
                a[k, p], a[k, q] = c * akp - s * akq, s * akp + c * akq
            for k in range(3):
                apk, aqk = a[p, k], a[q, k]
                a[p, k], a[q, k] = c * apk - s * aqk, s * apk + c * aqk
            for k in range(3):
                vkp, vkq = v[k, p], v[k, q]
                v[k, p], v[k, q] = c * vkp - s * vkq, s * vkp + c * vkq


@njit(cache=True)
def _eliminate_external_force(e, dy, k, g, b):
    """An unknown force at the root body's CoM minimised out of the six free-joint
    rows in closed form (``EffortRows._eliminate_external_force``). The reference's
    ``U diag(1 - sqrt(mu)) U^T`` from the SVD ``H = U S V^T`` is computed here as
    ``sum_j f(S_j^2) (H v_j)(H v_j)^T`` from the eigenvectors v_j of ``H^T H`` (3, 3),
    ``f(l) = (1 - 1/sqrt(1 + s^2 l)) / l = s^2 / (q (q + 1))``, ``q = sqrt(1 + s^2 l)``:
    the same matrix without a LAPACK call."""
    body = k.root_body
    mj_jac(dy.m, dy.d, e.jacp.ctypes.data, e.jacr.ctypes.data,
           dy.xipos[body].ctypes.data, body)  # fmt: skip
    v = dy.root_dofadr
    h = np.empty((6, 3))
    for r in range(6):
        for c in range(3):
            h[r, c] = e.jacp[c, v + r] * e.row_scale[v + r]
    gram = np.empty((3, 3))
    for a in range(3):
        for c in range(3):
            acc = 0.0
            for r in range(6):
                acc += h[r, a] * h[r, c]
            gram[a, c] = acc
    vec = np.empty((3, 3))
    sym3_eig(gram, vec)
    s2 = e.ext_sigma * e.ext_sigma
    proj = np.zeros((6, 6))  # U diag(1 - sqrt(mu)) U^T
    w = np.empty(6)
    for j in range(3):
        q = math.sqrt(1.0 + s2 * max(gram[j, j], 0.0))
        f = s2 / (q * (q + 1.0))
        for r in range(6):
            acc = 0.0
            for c in range(3):
                acc += h[r, c] * vec[c, j]
            w[r] = acc
        for r in range(6):
            for c in range(6):
                proj[r, c] += f * w[r] * w[c]
    tmp = np.empty(6)
    for ft in range(2):
        for c in range(6):
            for r in range(6):
                acc = 0.0
                for j in range(6):
                    acc += proj[r, j] * g[ft, v + j, c]
                tmp[r] = acc
            for r in range(6):
                g[ft, v + r, c] -= tmp[r]
    for r in range(6):
        acc = 0.0
        for j in range(6):
            acc += proj[r, j] * b[v + j]
        tmp[r] = acc
    for r in range(6):
        b[v + r] -= tmp[r]


@njit(cache=True)
def lu_solve(a, rhs, x):
    """``x`` = solve(a, rhs) for a square ``a`` by LU with partial pivoting (LAPACK's
    ``dgesv``, what ``np.linalg.solve`` runs, without its call overhead); ``a`` and
    ``rhs`` are overwritten. False, as LAPACK, if a pivot is exactly zero."""
    n = a.shape[0]
    for c in range(n):
        piv, best = c, abs(a[c, c])
        for r in range(c + 1, n):
            if abs(a[r, c]) > best:
                piv, best = r, abs(a[r, c])
        if best == 0.0:
            return False
        if piv != c:
            for j in range(n):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            rhs[c], rhs[piv] = rhs[piv], rhs[c]
        inv = 1.0 / a[c, c]
        for r in range(c + 1, n):
            f = a[r, c] * inv
            a[r, c] = f
            for j in range(c + 1, n):
                a[r, j] -= f * a[c, j]
            rhs[r] -= f * rhs[c]
    for r in range(n - 1, -1, -1):
        acc = rhs[r]
        for j in range(r + 1, n):
            acc -= a[r, j] * x[j]
        x[r] = acc / a[r, r]
    return True


@njit(cache=True)
def leg_wrenches(e, g, b, out):
    """(2, 6) foot-frame wrench each leg's own joint rows imply (``leg_wrenches``)."""
    for i in range(2):
        nl = e.leg_n[i]
        a = np.empty((nl, 6))
        rhs = np.empty(nl)
        for r in range(nl):
            a[r] = g[i, e.leg_dofs[i, r]]
            rhs[r] = b[e.leg_dofs[i, r]]
        if not np.isfinite(a).all() or not np.isfinite(rhs).all():
            out[i] = np.nan  # numpy propagates NaN here; numba's LAPACK calls refuse it
            continue
        if nl == 6 and lu_solve(a.copy(), rhs.copy(), out[i]):
            continue
        # more or fewer than 6 own joints, or singular: least squares, minimum norm
        out[i] = np.linalg.lstsq(a, rhs, rcond=1e-9)[0]


@njit(cache=True)
def lowest_point_heights(points, feet_pos, feet_rot, out):
    """(2,) height of each foot's lowest contact point above the other foot's [m]
    (``ContactEstimator.lowest_point_heights``)."""
    z0, z1 = np.inf, np.inf
    for i in range(2):
        best = np.inf
        for j in range(points.shape[1]):
            zz = feet_pos[i, 2] + (points[i, j, 0] * feet_rot[i, 2, 0]
                                   + points[i, j, 1] * feet_rot[i, 2, 1])  # fmt: skip
            best = min(best, zz)
        if i == 0:
            z0 = best
        else:
            z1 = best
    out[0], out[1] = z0 - z1, z1 - z0


# ``Contact.th``: the `ContactThresholds` in these slots
TH_ON_P, TH_OFF_P, TH_ON_U, TH_OFF_U, TH_MAX_H, TH_TOUCH_H = 0, 1, 2, 3, 4, 5
TH_FLIGHT_N, TH_OFF_QP, TH_OFF_LEG = 6, 7, 8  # flight force (< 0: no flight test)


@njit(cache=True)
def contact_flags(c, sc, leg_fz, has_fz, heights, planned, ground, loaded_fz, has_loaded,
                  out):  # fmt: skip
    """Contact flags ``out`` (2,) of ``contact.ContactEstimator.update`` (state in
    ``c.state`` and ``c.low``); ``loaded_fz`` (2,) read only if ``has_loaded``."""
    th, s, low = c.th, c.state, c.low
    if sc[SC_CON_FRESH] != 0.0:
        s[0], s[1] = planned[0], planned[1]
        sc[SC_CON_FRESH] = 0.0
    for i in range(2):
        high = heights[i] > th[TH_MAX_H]
        if not has_fz:
            if high:
                s[i] = False
            elif heights[i] < th[TH_TOUCH_H]:
                s[i] = True
            else:
                s[i] = s[i] if heights[1 - i] > th[TH_TOUCH_H] else planned[i]
            continue
        if planned[i]:
            on, off = th[TH_ON_P], th[TH_OFF_P]
        else:
            on, off = th[TH_ON_U], th[TH_OFF_U]
        low[i] = low[i] + 1 if leg_fz[i] < off else 0
        if high:
            s[i] = False
        elif s[i] and has_loaded:
            s[i] = loaded_fz[i] >= th[TH_OFF_QP] and low[i] < th[TH_OFF_LEG]
        elif leg_fz[i] < off:
            s[i] = False
        elif leg_fz[i] > on:
            s[i] = True
    flight = (
        th[TH_FLIGHT_N] >= 0.0
        and ground < th[TH_FLIGHT_N]
        and (not has_fz or max(leg_fz[0], leg_fz[1]) <= th[TH_ON_P])
    )
    if flight:
        s[0], s[1] = False, False
    elif not (s[0] or s[1]):  # the weight is carried: keep the more loaded (or lower) foot
        first = leg_fz[0] >= leg_fz[1] if has_fz else heights[0] <= heights[1]
        s[0 if first else 1] = True
    out[0], out[1] = s[0], s[1]
