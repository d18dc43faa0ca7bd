"""Compiled twins of the force features' per-step numpy calls (`features.cop_one`, the
observation assembly of `base.ForceFeatureWrapper`), bit for bit.

A force wrapper's step makes ~20 small numpy calls on the last substep's 8 corner forces
(the CoP of each foot, the contact flags, the observation's concatenation, cast and
clip), each 1-3 us of interpreter and call overhead here: one compiled call each
instead. The same IEEE operations in the same order, so the same bits:

- a foot's total force is numpy's ``add.reduce`` of its corners (`numpy_sum`: the
  pairwise summation numpy runs, eight partial sums from 8 values on);
- the CoP's numerator ``part @ points`` is ``np.dot(part, points, out)``: the same BLAS
  ``dgemv`` numpy's matmul calls (a plain loop rounds differently: no fused multiply-add);
- float32 casts round to nearest as numpy's; the clip keeps NaN and picks between
  equal values (signed zeros) as ``np.maximum`` / ``np.minimum`` do.

`tests/suralp_env/test_env_speed.py` holds them to the numpy definitions on random
forces (NaN, infinities, signed zeros, feet of 3 to 12 points) and the step digests to
the recorded outputs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MAX_POINTS = 128
"""Longest foot `numpy_sum` sums as numpy does (numpy splits longer ones recursively)."""


@njit(cache=True)
def numpy_sum(a):
    """``a.sum()`` of a 1-d float64 array of <= `MAX_POINTS` values as numpy computes it
    (sequentially below 8 values, else eight partial sums combined pairwise)."""
    n = a.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - n % 8:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return 0.0 + res  # the reduction's start value: -0.0 sums to 0.0 as numpy's


@njit(cache=True)
def foot_cops(f, pts_r, pts_l, min_force, cop, totals):
    """`features.cop_one` of ``f`` (n_right + n_left,) N into ``cop`` (4,) [m], each foot's
    total force into ``totals`` (2,) [N] (``f[:n_right].sum()``, ``f[n_right:].sum()``)."""
    nr = pts_r.shape[0]
    num = np.empty(2)
    for k in range(2):
        part = f[:nr] if k == 0 else f[nr:]
        total = numpy_sum(part)
        totals[k] = total
        if total > min_force:
            np.dot(part, pts_r if k == 0 else pts_l, num)
            cop[2 * k] = num[0] / total
            cop[2 * k + 1] = num[1] / total
        else:
            cop[2 * k] = 0.0
            cop[2 * k + 1] = 0.0


@njit(cache=True)
def observation(obs, forces, cop, contact, low, high, out):
    """``out`` (float32) = [obs, forces, cop, contact] cast to float32 and clipped as
    ``np.minimum(np.maximum(x, low), high)`` (each returns its second operand unless the
    first is beyond it or NaN: signed zeros and NaN as numpy's); ``contact`` may be empty
    (not appended)."""
    j = 0
    for v in obs:
        out[j] = np.float32(v)
        j += 1
    for v in forces:
        out[j] = np.float32(v)
        j += 1
    for v in cop:
        out[j] = np.float32(v)
        j += 1
    for v in contact:
        out[j] = np.float32(v)
        j += 1
    for i in range(j):
        v = out[i]
        if not (v > low[i] or np.isnan(v)):
            v = low[i]
        if not (v < high[i] or np.isnan(v)):
            v = high[i]
        out[i] = v
