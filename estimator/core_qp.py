"""Compiled QP 1 and QP 2 of one sample (twins of ``qp.FootWrenchQP.build``,
``build_from_rows`` and ``CornerForceQP.build`` plus the solve): P and q from the
sample, the constant rows and bounds of each contact pattern from the tables packed by
``compiled.py``, DAQP's C solver (``native.daqp_solve``)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .core_views import copy1, fill1, fill2
from .native import daqp_solve

EQ = 5  # DAQP's sense of an equality row


@njit(cache=True)
def qp1_centroidal(cf, q1, p, fp, fr, target, contact, a):
    """P and q of QP 1 (``FootWrenchQP.build``) for pattern ``p``; returns nv (``a``
    (12,) scratch)."""
    nf = q1.nfeet[p]
    nv = 6 * nf
    c = q1.c
    fill2(c, 0.0)
    for k in range(nf):
        i = q1.feet[p, k]
        r = fr[i]
        x, y, z = fp[i, 0], fp[i, 1], fp[i, 2]
        o = 6 * k
        for col in range(3):
            c[0, o + col] = r[0, col]
            c[1, o + col] = r[1, col]
            c[2, o + col] = r[2, col]
            c[3, o + col] = y * r[2, col] - z * r[1, col]
            c[4, o + col] = z * r[0, col] - x * r[2, col]
            c[5, o + col] = x * r[1, col] - y * r[0, col]
            c[3, o + 3 + col] = r[0, col]
            c[4, o + 3 + col] = r[1, col]
            c[5, o + 3 + col] = r[2, col]
    share = -1.0
    if cf.share_weight > 0 and contact[0] and contact[1] and nf == 2:
        rx, ry = fp[0, 0], fp[0, 1]
        dx, dy = fp[1, 0] - rx, fp[1, 1] - ry
        den = dx * dx + dy * dy
        share = 0.5 if den < 1e-12 else min(max((-rx * dx - ry * dy) / den, 0.0), 1.0)
    _normal_equations(cf, q1, c, 6, nv, target)
    if share >= 0.0:
        fill1(a, 0.0)
        for col in range(3):
            a[col] = share * fr[0, 2, col]
            a[6 + col] = -(1.0 - share) * fr[1, 2, col]
        for r in range(12):
            for col in range(12):
                q1.p[r * 12 + col] += 2.0 * cf.share_weight * a[r] * a[col]
    return nv


@njit(cache=True)
def _normal_equations(cf, q1, c, rows, nv, rhs):
    """``P = 2 (C'C + w I)``, ``q = -lf C' rhs`` into ``q1.p`` (nv, nv) and ``q1.q``.

    P is symmetric: each entry below the diagonal is the one above it (the same
    products summed in the same order), so only the upper triangle is summed. The
    sums run row by row of C (each entry still adds its products in row order, so
    the result is the same to the bit): the inner loop reads C's rows contiguously."""
    p, q = q1.p, q1.q
    for r in range(nv):
        for col in range(r, nv):
            p[r * nv + col] = 0.0
        q[r] = 0.0
    for j in range(rows):
        cj = c[j]
        for r in range(nv):
            a = cj[r]
            o = r * nv
            for col in range(r, nv):
                p[o + col] += a * cj[col]
            q[r] += rhs[j] * a
    for r in range(nv):
        for col in range(r, nv):
            acc = p[r * nv + col]
            if r == col:
                acc += cf.qp1_weight
            p[r * nv + col] = 2.0 * acc
            p[col * nv + r] = 2.0 * acc
        q[r] = -cf.linear_factor * q[r]


@njit(cache=True)
def qp1_effort(cf, q1, p, g, b):
    """P and q of QP 1 from the effort rows (``FootWrenchQP.build_from_rows``)."""
    nf = q1.nfeet[p]
    nv = 6 * nf
    rows = g.shape[1]
    c = q1.ce
    for k in range(nf):
        i = q1.feet[p, k]
        for j in range(rows):
            for col in range(6):
                c[j, 6 * k + col] = g[i, j, col]
    _normal_equations(cf, q1, c, rows, nv, b)
    return nv


@njit(cache=True)
def qp1_unconstrained(q1, p, nv, m, c):
    """QP 1's solution without DAQP when no row binds: the unconstrained minimiser
    ``x = -P^-1 q`` (Cholesky) into ``q1.x`` if it satisfies every row of pattern ``p``
    (then it is the optimum, the one DAQP's cold start returns first, with zero
    multipliers, written to ``q1.lam``). False (DAQP solves) if a row binds or is an
    equality, or P is not positive definite. True on ~90% of the walk's samples. ``c``
    (>= nv, >= nv) scratch: the Cholesky factor."""
    a, lo, up, sense = q1.a[p], q1.lower[p], q1.upper[p], q1.sense[p]
    for j in range(m):
        if sense[j] != 0:
            return False
    for r in range(nv):
        for k in range(r + 1):
            acc = q1.p[r * nv + k]
            for j in range(k):
                acc -= c[r, j] * c[k, j]
            if r == k:
                if acc <= 0.0:
                    return False
                c[r, r] = np.sqrt(acc)
            else:
                c[r, k] = acc / c[k, k]
    x = q1.x
    for r in range(nv):  # C y = -q
        acc = -q1.q[r]
        for j in range(r):
            acc -= c[r, j] * x[j]
        x[r] = acc / c[r, r]
    for r in range(nv - 1, -1, -1):  # C^T x = y
        acc = x[r]
        for j in range(r + 1, nv):
            acc -= c[j, r] * x[j]
        x[r] = acc / c[r, r]
    for j in range(m):
        acc = 0.0
        for k in range(nv):
            acc += a[j * nv + k] * x[k]
        if acc > up[j] or acc < lo[j]:
            return False
    for j in range(m):
        q1.lam[j] = 0.0
    return True


@njit(cache=True)
def _project(h, i, x, y):
    """``(x, y)`` moved onto foot ``i``'s contact hull if outside (``project_into_hull``)."""
    k = h.k[i]
    inside = True
    for j in range(k):
        if h.normals[i, j, 0] * x + h.normals[i, j, 1] * y > h.offsets[i, j]:
            inside = False
    if inside:
        return x, y
    bx, by, best = x, y, np.inf
    for j in range(k):
        ax_, ay_ = h.verts[i, j, 0], h.verts[i, j, 1]
        jn = (j + 1) % k
        ex, ey = h.verts[i, jn, 0] - ax_, h.verts[i, jn, 1] - ay_
        t = min(1.0, max(0.0, ((x - ax_) * ex + (y - ay_) * ey) / (ex * ex + ey * ey)))
        cx, cy = ax_ + t * ex, ay_ + t * ey
        d = (x - cx) * (x - cx) + (y - cy) * (y - cy)
        if d < best:
            bx, by, best = cx, cy, d
    return bx, by


@njit(cache=True)
def qp2(cf, q2, h, corners, act2, pattern, wrench, cop, loaded0, loaded1, cp):
    """QP 2 (``CornerForceQP``) of the loaded feet into one sample's output rows
    ``corners``, ``act2`` (active rows) and ``pattern[1]``; returns the DAQP exit flag
    (1 if the equality solution served) and the solve time [s] (``cp`` (4,) scratch)."""
    p = 2 if (loaded0 and loaded1) else (0 if loaded0 else 1)
    nf = 2 if p == 2 else 1
    nv, m = q2.nv[p], q2.m[p]
    copy1(cp, cop)
    for ft in range(2):
        if cf.project and ((ft == 0 and loaded0) or (ft == 1 and loaded1)):
            cp[2 * ft], cp[2 * ft + 1] = _project(h, ft, cop[2 * ft], cop[2 * ft + 1])
    lo, up, rhs, q = q2.lo, q2.up, q2.rhs, q2.q
    for j in range(m):
        lo[j], up[j] = q2.lower[p, j], q2.upper[p, j]
    for k in range(nf):
        ft = k if p == 2 else p
        f = wrench[ft, 2]
        if cf.qp2_exact:
            rhs[3 * k], rhs[3 * k + 1], rhs[3 * k + 2] = f, f * cp[2 * ft], f * cp[2 * ft + 1]
            for j in range(3):
                lo[nv + 3 * k + j] = rhs[3 * k + j]
                up[nv + 3 * k + j] = rhs[3 * k + j]
        else:
            rhs[2 * k] = f * cp[2 * ft] * q2.scale[p, 2 * k]
            rhs[2 * k + 1] = f * cp[2 * ft + 1] * q2.scale[p, 2 * k + 1]
            rhs[2 * nf + k] = f
            lo[nv + k] = f
            up[nv + k] = f
    if cf.qp2_exact:
        for r in range(nv):
            q[r] = 0.0
    else:
        for r in range(nv):
            acc = 0.0
            for j in range(2 * nf):
                acc += q2.ct[p, r * 2 * nf + j] * rhs[j]
            q[r] = -2.0 * acc
    x = q2.x
    rl = q2.rlen[p]
    solve = not cf.fast_path
    if cf.fast_path:
        for r in range(nv):
            acc = 0.0
            for j in range(rl):
                acc += q2.lin[p, r * rl + j] * rhs[j]
            x[r] = acc
            if acc < 0.0:
                solve = True
    flag, t = 1, 0.0
    fill1(act2, 0)
    if solve:
        flag, t = daqp_solve(q2.buf, q2.p[p], q, q2.a[p], up, lo, q2.sense[p], q2.ws, x,
                             q2.lam, nv, m, nv)  # fmt: skip
        if flag <= 0:
            return flag, t
        for j in range(m):
            act2[j] = q2.lam[j] != 0.0 and q2.sense[p, j] != EQ
    pattern[1] = p
    # the right foot's corners, then the left's (``feet.FeetGeometry.slices``)
    if p == 2:
        for r in range(nv):
            corners[r] = x[r]
    else:
        o0 = 0 if p == 0 else cf.n_r
        for r in range(nv):
            corners[o0 + r] = x[r]
    return flag, t
