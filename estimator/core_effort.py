"""Compiled (numba) kernels of the effort rows (twins of ``effort.EffortRows``):
`effort_rows` (``build``, with the push-force elimination), `leg_wrenches`
(``leg_wrenches``), and the small dense solvers they use without LAPACK's call
overhead (`lu_solve`, `sym3_eig`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .core_kernels import foot_frames
from .core_views import copy1, copy2, fill2
from .native import mj_jac, mj_jacSite


@njit(cache=True)
def effort_rows(e, dy, k, effort, g, b, w):
    """Weighted rows ``g`` (2, m, 6), ``b`` (m,) of ``effort.EffortRows.build`` (``w``:
    the core's scratch, ``core_layout.EffortWork``)."""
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
            a = w.leg_a[:nl]
            for r in range(nl):
                copy1(a[r], g[i, e.leg_dofs[i, r]])
            r0 = e.prior_r0[i]
            if not _finite2(a):
                g[i, r0 : r0 + kk] = np.nan
                continue
            _prior_rows(a, kk, e.prior_scale[i], g[i, r0 : r0 + kk])
    if e.ext_sigma > 0:
        _eliminate_external_force(e, dy, k, g, b, w)


@njit(cache=True)
def _finite2(a):
    """``np.isfinite(a).all()`` of a 2-d array, without its temporary."""
    for r in range(a.shape[0]):
        for c in range(a.shape[1]):
            if not np.isfinite(a[r, c]):
                return False
    return True


@njit(cache=True)
def _finite1(a):
    """``np.isfinite(a).all()`` of a 1-d array, without its temporary."""
    for v in a:  # noqa: SIM110  (a loop numba compiles)
        if not np.isfinite(v):
            return False
    return True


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
def _eliminate_external_force(e, dy, k, g, b, w):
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
    h = w.h63
    for r in range(6):
        for c in range(3):
            h[r, c] = e.jacp[c, v + r] * e.row_scale[v + r]
    gram = w.gram
    for a in range(3):
        for c in range(3):
            acc = 0.0
            for r in range(6):
                acc += h[r, a] * h[r, c]
            gram[a, c] = acc
    vec = w.vec
    sym3_eig(gram, vec)
    s2 = e.ext_sigma * e.ext_sigma
    proj = w.proj  # U diag(1 - sqrt(mu)) U^T
    fill2(proj, 0.0)
    wv = w.w6
    for j in range(3):
        q = math.sqrt(1.0 + s2 * max(gram[j, j], 0.0))
        f = s2 / (q * (q + 1.0))
        for r in range(6):
            acc = 0.0
            for c in range(3):
                acc += h[r, c] * vec[c, j]
            wv[r] = acc
        for r in range(6):
            for c in range(6):
                proj[r, c] += f * wv[r] * wv[c]
    tmp = w.tmp6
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
def leg_wrenches(e, g, b, out, w):
    """(2, 6) foot-frame wrench each leg's own joint rows imply (``leg_wrenches``;
    ``w``: the core's scratch, ``core_layout.EffortWork``)."""
    for i in range(2):
        nl = e.leg_n[i]
        a, rhs = w.leg_a[:nl], w.leg_rhs[:nl]
        for r in range(nl):
            copy1(a[r], g[i, e.leg_dofs[i, r]])
            rhs[r] = b[e.leg_dofs[i, r]]
        if not _finite2(a) or not _finite1(rhs):
            out[i] = np.nan  # numpy propagates NaN here; numba's LAPACK calls refuse it
            continue
        a2, rhs2 = w.leg_a2[:nl], w.leg_rhs2[:nl]
        copy2(a2, a)
        copy1(rhs2, rhs)
        if nl == 6 and lu_solve(a2, rhs2, out[i]):
            continue
        # more or fewer than 6 own joints, or singular: least squares, minimum norm
        _lstsq(a, rhs, out[i])


# LAPACK's results are fresh arrays: these two need numba's runtime (NRT), which the
# rest of the core, compiled without it (``core_step``), does not use
@njit(cache=True, _nrt=True)
def _prior_rows(a, kk, scale, rows):
    """``rows`` (kk, 6): the last ``kk`` right singular vectors of ``a`` times ``scale``."""
    vt = np.linalg.svd(a)[2]
    for r in range(kk):
        for c in range(6):
            rows[r, c] = scale * vt[6 - kk + r, c]


@njit(cache=True, _nrt=True)
def _lstsq(a, rhs, out):
    """``out`` = the minimum-norm least-squares solution of ``a x = rhs``."""
    out[:] = np.linalg.lstsq(a, rhs, rcond=1e-9)[0]
