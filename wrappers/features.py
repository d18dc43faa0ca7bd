"""The force features both force conditions append, computed one way for both.

Layout (12 values, optionally 14, on SURALP): the corner normal forces [R1..R4, L1..L4]
in N (n_right + n_left values: the right foot's, then the left's; feet may have
different numbers of contact points), then the CoP of each foot [x_R, y_R, x_L, y_L]
in its own frame in m, then (optionally) the contact flags [right, left] as 0/1.

``points`` below is an (n, 2) array for feet alike, or a pair of (n_right, 2) and
(n_left, 2) arrays [m], foot frames.
"""

from __future__ import annotations

import numpy as np

FORCE_LIMIT_N = 5000.0
"""Upper bound of a corner-force feature in the observation space (~4.5 mg)."""

MIN_FOOT_FORCE_N = 20.0
"""Below this total normal force a foot's CoP is reported as 0 (no contact)."""


def cop_from_corner_forces(
    corner_forces: np.ndarray, points: np.ndarray, min_force_n: float = MIN_FOOT_FORCE_N
) -> np.ndarray:
    """CoP of each foot from its corner normal forces.

    Args:
        corner_forces: (..., n_right + n_left) N, [right corners, left corners].
        points: contact points (x, y) in the foot frames, m (see the module docstring).
        min_force_n: a foot carrying less has CoP 0.

    Returns:
        (..., 4) [x_R, y_R, x_L, y_L] in each foot's frame, m: the force-weighted
        centroid of the corners, i.e. (-M_y / F_z, M_x / F_z) of a flat sole.
    """
    f = np.asarray(corner_forces, dtype=float)
    feet = foot_points(points)
    nr, nl = len(feet[0]), len(feet[1])
    if f.shape[-1] != nr + nl:
        raise ValueError(f"corner_forces must end in {nr + nl} values, got shape {f.shape}")
    if f.ndim == 1:  # one sample (the wrappers' case, each step): `_cop_one`
        return cop_one(f, feet, min_force_n)
    out = []
    for part, pts in ((f[..., :nr], feet[0]), (f[..., nr:], feet[1])):
        total = part.sum(axis=-1)
        loaded = total > min_force_n
        cop = part @ pts / np.where(loaded, total, 1.0)[..., None]
        out.append(np.where(loaded[..., None], cop, 0.0))
    return np.concatenate(out, axis=-1)


def cop_one(
    f: np.ndarray, feet: tuple[np.ndarray, np.ndarray], min_force_n: float = MIN_FOOT_FORCE_N
) -> np.ndarray:
    """`cop_from_corner_forces` of one sample: ``f`` (n_right + n_left,) float N, ``feet``
    the `foot_points` pair (not checked: the caller's own). The same numpy operations
    on the same values (sum, matrix product, division), so the same bits, with the
    selections (``np.where``, ``np.concatenate``) done in Python: ~4x fewer calls."""
    nr = len(feet[0])
    out = np.empty(4)
    for k, (part, pts) in enumerate(((f[:nr], feet[0]), (f[nr:], feet[1]))):
        total = part.sum(axis=-1)
        out[2 * k : 2 * k + 2] = (part @ pts / total) if total > min_force_n else 0.0
    return out


def foot_points(points) -> tuple[np.ndarray, np.ndarray]:
    """``points`` as the pair of [right, left] (n_i, 2) arrays [m]."""
    if isinstance(points, (list, tuple)) and len(points) == 2 and np.ndim(points[0]) == 2:
        return (np.asarray(points[0], dtype=float), np.asarray(points[1], dtype=float))
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 3:
        return (pts[0], pts[1])
    return (pts, pts)


def feature_bounds(points: np.ndarray, with_contact: bool) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the feature vector: forces in [0, FORCE_LIMIT_N], CoP in the
    contact points' bounding box (and 0 when unloaded), flags in [0, 1]."""
    feet = foot_points(points)
    k = len(feet[0]) + len(feet[1])
    lo_xy = [np.minimum(p.min(axis=0), 0.0) for p in feet]
    hi_xy = [np.maximum(p.max(axis=0), 0.0) for p in feet]
    low = [np.zeros(k), *lo_xy]
    high = [np.full(k, FORCE_LIMIT_N), *hi_xy]
    if with_contact:
        low.append(np.zeros(2))
        high.append(np.ones(2))
    return np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32)
