"""The force features both force conditions append, computed one way for both.

Layout (12 values, optionally 14): 8 corner normal forces [R1..R4, L1..L4] in N,
then the CoP of each foot [x_R, y_R, x_L, y_L] in its own frame in m, then
(optionally) the contact flags [right, left] as 0/1.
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
        corner_forces: (..., 2n) N, [right corners, left corners].
        points: (n, 2) contact points (x, y) in the foot frame, m (same for both feet).
        min_force_n: a foot carrying less has CoP 0.

    Returns:
        (..., 4) [x_R, y_R, x_L, y_L] in each foot's frame, m: the force-weighted
        centroid of the corners, i.e. (-M_y / F_z, M_x / F_z) of a flat sole.
    """
    f = np.asarray(corner_forces, dtype=float)
    n = points.shape[0]
    if f.shape[-1] != 2 * n:
        raise ValueError(f"corner_forces must end in {2 * n} values, got shape {f.shape}")
    if f.ndim == 1:  # one step's (2n,): plain floats (a dozen numpy calls cost ~10 us)
        return _cop_one(f.tolist(), points.tolist(), n, min_force_n)
    feet = f.reshape(f.shape[:-1] + (2, n))
    total = feet.sum(axis=-1)
    loaded = total > min_force_n
    cop = feet @ points / np.where(loaded, total, 1.0)[..., None]
    cop = np.where(loaded[..., None], cop, 0.0)
    return cop.reshape(f.shape[:-1] + (4,))


def _cop_one(f: list, pts: list, n: int, min_force_n: float) -> np.ndarray:
    out = [0.0, 0.0, 0.0, 0.0]
    for i in (0, 1):
        foot = f[i * n : i * n + n]
        total = sum(foot)
        if total > min_force_n:
            out[2 * i] = sum(fk * p[0] for fk, p in zip(foot, pts, strict=True)) / total
            out[2 * i + 1] = sum(fk * p[1] for fk, p in zip(foot, pts, strict=True)) / total
    return np.array(out)


def feature_bounds(points: np.ndarray, with_contact: bool) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the feature vector: forces in [0, FORCE_LIMIT_N], CoP in the
    contact points' bounding box (and 0 when unloaded), flags in [0, 1]."""
    n = points.shape[0]
    lo_xy = np.minimum(points.min(axis=0), 0.0)
    hi_xy = np.maximum(points.max(axis=0), 0.0)
    low = [np.zeros(2 * n), np.tile(lo_xy, 2)]
    high = [np.full(2 * n, FORCE_LIMIT_N), np.tile(hi_xy, 2)]
    if with_contact:
        low.append(np.zeros(2))
        high.append(np.ones(2))
    return np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32)
