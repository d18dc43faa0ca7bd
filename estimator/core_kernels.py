"""Compiled (numba) per-sample kernels of the estimator's stages.

Each function here is the compiled twin of one stage of the Python reference, line
for line: `mahony` of ``orientation.MahonyFilter.update``, `forward_kinematics` of
``kinematics.MujocoKinematics.forward``, `dynamics_target` of
``dynamics.InverseDynamicsWrench.target`` (the effort rows are in ``core_effort.py``,
contact estimation in ``core_contact.py``). They work on
plain arrays (the parameter and state tuples built by ``compiled.py``) and call
MuJoCo's C functions on the Python objects' ``MjData`` (``native.py``). (With the IMU
on the root body and inverse dynamics, the foot poses come from the dynamics' MjData,
where ``mj_inverse`` computed them: the kinematics' own MjData is then not updated.)
Legs are chains of any length: every DoF list is an index array.

Scalars of the filters' state live in one float array ``sc`` (indices below).
"""

from __future__ import annotations

import math

from numba import njit

from .core_views import copy1
from .native import (
    mj_comPos,
    mj_comVel,
    mj_inverse,
    mj_jacSite,
    mj_kinematics,
    mj_objectAcceleration,
    mj_rne,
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
SC_HAS_LAST = 11  # an estimate was found since the reset (its foot loads are evidence)
N_SC = 12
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
        copy1(y, x)
    else:
        a = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
        for j in range(y.shape[0]):
            y[j] += a * (x[j] - y[j])


@njit(cache=True)
def root_quat(k, imu_quat, joint_pos, out, rel):
    """World <- root quaternion from the IMU's (kinematics of the IMU chain if needed;
    ``rel`` (4,) scratch)."""
    if k.imu_on_root:
        mju_mulQuat(out.ctypes.data, imu_quat.ctypes.data, k.root_from_imu_conj.ctypes.data)
        return
    a = k.root_qposadr
    k.qpos[a + 3], k.qpos[a + 4], k.qpos[a + 5], k.qpos[a + 6] = 1.0, 0.0, 0.0, 0.0
    for j in range(joint_pos.shape[0]):
        k.qpos[k.joint_qposadr[j]] = joint_pos[j]
    mj_kinematics(k.m, k.d)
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
def forward_kinematics(k, imu_quat, joint_pos, root_q, feet_pos_rel_com, feet_rot, rel):
    """Foot poses relative to the CoM (world axes); ``root_q`` (4,) receives the root
    quaternion (``rel`` (4,) scratch)."""
    root_quat(k, imu_quat, joint_pos, root_q, rel)
    a = k.root_qposadr
    for j in range(4):
        k.qpos[a + 3 + j] = root_q[j]
    for j in range(joint_pos.shape[0]):
        k.qpos[k.joint_qposadr[j]] = joint_pos[j]
    mj_kinematics(k.m, k.d)
    mj_comPos(k.m, k.d)
    feet_rel_com(k.xpos, k.xmat, k.site_xpos, k.site_xmat, k.subtree_com, k, feet_pos_rel_com,
                 feet_rot)  # fmt: skip


@njit(cache=True)
def feet_rel_com(xpos, xmat, site_xpos, site_xmat, subtree_com, k, pos, rot):
    """Foot poses of an MjData whose kinematics and CoM are computed, positions
    relative to the robot's CoM (world axes)."""
    foot_frames(xpos, xmat, site_xpos, site_xmat, k, pos, rot)
    for i in range(2):
        for r in range(3):
            pos[i, r] -= subtree_com[k.root_body, r]


@njit(cache=True)
def _free_joint_wrench(qfrc, v, r_root, com, out, m):
    """The free joint's generalised force as the wrench ``out`` (6,) about the CoM
    ``com`` (``m`` (3,) scratch)."""
    fx, fy, fz = qfrc[v], qfrc[v + 1], qfrc[v + 2]
    for r in range(3):
        m[r] = r_root[r, 0] * qfrc[v + 3] + r_root[r, 1] * qfrc[v + 4] + r_root[r, 2] * qfrc[v + 5]
    cx, cy, cz = com[0], com[1], com[2]
    out[0], out[1], out[2] = fx, fy, fz
    out[3] = m[0] - (cy * fz - cz * fy)
    out[4] = m[1] - (cz * fx - cx * fz)
    out[5] = m[2] - (cx * fy - cy * fx)


@njit(cache=True)
def inverse_dynamics(dy):
    """``qfrc_inverse`` of the dynamics' MjData (qpos, qvel, qacc set): ``mj_inverse``, or
    where ``compiled.py`` found it equal on this model (no passive forces, constraints
    disabled) the part of it that matters, ``mj_rne`` with the accelerations plus the
    armature's ``armature * qacc`` (~2 us less per sample on SURALP)."""
    if not dy.use_rne:
        mj_inverse(dy.m, dy.d)
        return
    mj_kinematics(dy.m, dy.d)
    mj_comPos(dy.m, dy.d)
    mj_comVel(dy.m, dy.d)
    mj_rne(dy.m, dy.d, 1, dy.qfrc.ctypes.data)
    for j in range(dy.qfrc.shape[0]):
        dy.qfrc[j] += dy.armature[j] * dy.qacc[j]


@njit(cache=True)
def mat3_vec(a, x, out):
    """``out = a @ x`` for a (3, 3) ``a`` and (3,) ``x`` (a plain loop, no BLAS call)."""
    for r in range(3):
        out[r] = a[r, 0] * x[0] + a[r, 1] * x[1] + a[r, 2] * x[2]


@njit(cache=True)
def mat3_mat3t(a, b, out):
    """``out = a @ b.T`` for (3, 3) ``a``, ``b`` (a plain loop, no BLAS call)."""
    for r in range(3):
        for c in range(3):
            out[r, c] = a[r, 0] * b[c, 0] + a[r, 1] * b[c, 1] + a[r, 2] * b[c, 2]


@njit(cache=True)
def dynamics_target(dy, k, sc, st, root_q, imu_rot, gyro, accel, joint_pos, joint_vel,
                    has_vel, dt, gravity, out, w):  # fmt: skip
    """Inverse-dynamics ground wrench ``out`` (6,) (force world, moment about the CoM);
    ``root_q``: this sample's world <- root quaternion (from `forward_kinematics`);
    ``w``: the core's scratch (``core_layout.DynWork``). The 3x3 products are plain
    loops (`mat3_vec`, `mat3_mat3t`), not BLAS calls: each call's overhead was more
    than its arithmetic. Their sums may round differently from the reference's ``@``
    (last bits only; the tests hold both paths to 1e-6 N on whole walks)."""
    n = joint_pos.shape[0]
    qd = w.qd
    fresh = sc[SC_DYN_FRESH] != 0.0
    for j in range(n):
        if has_vel:
            qd[j] = joint_vel[j]
        elif fresh:
            qd[j] = 0.0
        else:
            qd[j] = (joint_pos[j] - st.prev_q[j]) / dt
    v = dy.root_dofadr
    w_body = w.w_body
    if k.imu_on_root:
        mat3_vec(dy.r_root_imu, gyro, w_body)
    else:  # pose of the sample into the dynamics' MjData, then the IMU chain's share
        a = dy.root_qposadr
        for j in range(4):
            dy.qpos[a + 3 + j] = root_q[j]
        for j in range(n):
            dy.qpos[dy.joint_qposadr[j]] = joint_pos[j]
        mj_kinematics(dy.m, dy.d)
        mj_comPos(dy.m, dy.d)
        mj_jacSite(dy.m, dy.d, dy.jacp.ctypes.data, dy.jacr.ctypes.data, k.imu_site)
        w_world = w.w_world
        mat3_vec(imu_rot, gyro, w_world)
        for r in range(3):
            for j in range(n):
                w_world[r] -= dy.jacr[r, dy.joint_dofadr[j]] * qd[j]
        xm = dy.xmat[k.root_body]
        for c in range(3):
            w_body[c] = xm[c] * w_world[0] + xm[3 + c] * w_world[1] + xm[6 + c] * w_world[2]
    if fresh:
        sc[SC_DYN_FRESH] = 0.0
    else:
        dqd, dw = w.dqd, w.dw
        for j in range(n):
            dqd[j] = (qd[j] - st.prev_qd[j]) / dt
        for j in range(3):
            dw[j] = (w_body[j] - st.prev_w[j]) / dt
        lowpass(st.qdd, dqd, dy.qdd_cutoff, dt)
        lowpass(st.alpha, dw, dy.alpha_cutoff, dt)
    copy1(st.prev_q, joint_pos)
    copy1(st.prev_qd, qd)
    copy1(st.prev_w, w_body)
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
        ia = w.v3
        mat3_vec(imu_rot, accel, ia)
        for j in range(3):
            qacc[v + j] = ia[j] - dy.acc6[3 + j]
        inverse_dynamics(dy)
        r_root = dy.xmat[k.root_body].reshape(3, 3)
        _free_joint_wrench(dy.qfrc, v, r_root, dy.subtree_com[k.root_body], out, w.m3)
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
    r_root, v4 = w.r33, w.v4
    mat3_mat3t(imu_rot, dy.r_root_imu, r_root)
    mat3_vec(r_root, w_body, v4[0])
    mat3_vec(r_root, st.alpha, v4[1])
    mat3_vec(r_root, dy.imu_pos_in_root, v4[2])
    mat3_vec(imu_rot, accel, v4[3])
    wx, wy, wz = v4[0, 0], v4[0, 1], v4[0, 2]
    ax, ay, az = v4[1, 0], v4[1, 1], v4[1, 2]
    rx, ry, rz = v4[2, 0], v4[2, 1], v4[2, 2]
    ux, uy, uz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
    gx, gy, gz = v4[3, 0] + gravity[0], v4[3, 1] + gravity[1], v4[3, 2] + gravity[2]
    qacc[v] = gx - (ay * rz - az * ry) - (wy * uz - wz * uy)
    qacc[v + 1] = gy - (az * rx - ax * rz) - (wz * ux - wx * uz)
    qacc[v + 2] = gz - (ax * ry - ay * rx) - (wx * uy - wy * ux)
    for j in range(3):
        qacc[v + 3 + j] = st.alpha[j]
    for j in range(n):
        qacc[jd[j]] = st.qdd[j]
    inverse_dynamics(dy)
    _free_joint_wrench(dy.qfrc, v, r_root, dy.subtree_com[k.root_body], out, w.m3)
