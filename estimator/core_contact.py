"""Compiled (numba) kernels of contact-state estimation (twins of
``contact.ContactEstimator``): `lowest_point_heights` and `contact_flags`."""

from __future__ import annotations

import numpy as np
from numba import njit

from .core_kernels import SC_CON_FRESH


@njit(cache=True)
def lowest_point_heights(points, npts, feet_pos, feet_rot, out):
    """(2,) height of each foot's lowest contact point above the other foot's [m]
    (``ContactEstimator.lowest_point_heights``); foot i's points are the first
    ``npts[i]`` of ``points[i]``."""
    z0, z1 = np.inf, np.inf
    for i in range(2):
        best = np.inf
        for j in range(npts[i]):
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
TH_OFF_MEAN, TH_OFF_SHARE, TH_ON_MAX_H = 9, 10, 11  # 1.0: windowed lift-off; < 0: no gate


@njit(cache=True)
def _numpy_mean(a):
    """``a.mean()`` of a 1-d float64 array as numpy computes it (pairwise summation:
    eight partial sums for 8 <= n <= 128), so both paths take the same decisions."""
    n = a.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res / n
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
    return res / n


@njit(cache=True)
def contact_flags(c, sc, leg_fz, has_fz, heights, planned, ground, loaded_fz, has_loaded,
                  out):  # fmt: skip
    """Contact flags ``out`` (2,) of ``contact.ContactEstimator.update`` (state in
    ``c.state``, ``c.low``, the lift-off window ``c.win`` and ``c.on_n``); ``loaded_fz``
    (2,) read only if ``has_loaded``."""
    th, s, low, win, on_n = c.th, c.state, c.low, c.win, c.on_n
    k = win.shape[1]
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
        if s[i]:
            win[i, on_n[i] % k] = leg_fz[i]
            on_n[i] += 1
        if high:
            s[i] = False
        elif s[i] and has_loaded:
            if th[TH_OFF_MEAN] != 0.0:
                leg_low = on_n[i] >= k and _numpy_mean(win[i]) < th[TH_OFF_SHARE] * off
            else:
                leg_low = low[i] >= th[TH_OFF_LEG]
            s[i] = loaded_fz[i] >= th[TH_OFF_QP] and not leg_low
        elif leg_fz[i] < off:
            s[i] = False
        elif leg_fz[i] > on and (th[TH_ON_MAX_H] < 0.0 or heights[i] < th[TH_ON_MAX_H]):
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
    for i in range(2):
        if not s[i]:
            on_n[i] = 0  # the window restarts at the next switch on
    out[0], out[1] = s[0], s[1]
