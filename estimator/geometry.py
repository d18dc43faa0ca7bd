"""Small geometric helpers: support hulls, rectangles, skew matrices, quaternions.

Quaternions are (4,) arrays ``[w, x, y, z]`` (MuJoCo's order); rotation matrices
``R_a_from_b`` map vectors in frame b to frame a.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError, ShapeError


def skew(v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(3,3) matrix ``[v]x`` with ``[v]x @ u == cross(v, u)``."""
    s = np.zeros((3, 3)) if out is None else out
    s[0, 1], s[0, 2] = -v[2], v[1]
    s[1, 0], s[1, 2] = v[2], -v[0]
    s[2, 0], s[2, 1] = -v[1], v[0]
    return s


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(3,3) rotation matrix of a unit quaternion ``q`` (4,) wxyz."""
    w, x, y, z = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def mat_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) wxyz, w >= 0, of a (3,3) rotation matrix."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    qa = np.asarray(q)
    qa /= np.linalg.norm(qa)
    return -qa if qa[0] < 0 else qa


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices (k,2) of the convex hull of ``points`` (n,2), counter-clockwise.

    Raises:
        ConfigError: fewer than three non-collinear points (the hull has no area).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ShapeError("contact points", ("n", 2), pts.shape)
    uniq = sorted({(float(x), float(y)) for x, y in pts})

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in uniq:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(uniq):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]
    if len(hull) < 3:
        raise ConfigError(
            f"contact points {pts.tolist()} span no area: need 3 or more non-collinear points"
        )
    return np.asarray(hull)


def hull_halfplanes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes ``a_k . p <= b_k`` of the hull of ``points`` (n,2).

    Returns:
        normals (k,2) unit outward normals and offsets (k,) [m].
    """
    v = convex_hull(points)
    edges = np.roll(v, -1, axis=0) - v
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, v)
    return normals, offsets


def project_into_hull(
    p: np.ndarray, normals: np.ndarray, offsets: np.ndarray, vertices: np.ndarray
) -> np.ndarray:
    """Closest point (2,) of the convex polygon to ``p`` (2,); ``p`` itself if inside."""
    if np.all(normals @ p <= offsets):
        return p
    best, best_d = p, math.inf
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        ab = b - a
        t = min(1.0, max(0.0, float((p - a) @ ab) / float(ab @ ab)))
        c = a + t * ab
        d = float((p - c) @ (p - c))
        if d < best_d:
            best, best_d = c, d
    return best


def axis_aligned_rectangle(points: np.ndarray) -> tuple[np.ndarray, float, float] | None:
    """``(center (2,), half_x, half_y)`` [m] if the hull of ``points`` is an axis-aligned
    rectangle, else ``None``."""
    v = convex_hull(points)
    lo, hi = v.min(axis=0), v.max(axis=0)
    if len(v) != 4:
        return None
    corners = {(lo[0], lo[1]), (lo[0], hi[1]), (hi[0], lo[1]), (hi[0], hi[1])}
    for x, y in v:
        if min(abs(x - cx) + abs(y - cy) for cx, cy in corners) > 1e-12:
            return None
    return (lo + hi) / 2.0, float(hi[0] - lo[0]) / 2.0, float(hi[1] - lo[1]) / 2.0
