"""The two feet's contact geometry as the estimator's stages use it.

Each foot has its own contact points (x, y) in its foot frame, and its own number of
them: a corner vector holds the right foot's ``n_right`` values, then the left's
``n_left``. Here: the support hulls, the CoP formula, moving a CoP into its hull, the
contact flags checked against the feet's heights, and the CoM share prior.
"""

from __future__ import annotations

import numpy as np

from .geometry import hull_halfplanes, project_into_hull
from .sample import high_foot_note

FOOT_NAMES = ("right", "left")


def cop_of(w, paper_sign: bool = False) -> tuple[float, float]:
    """CoP (x, y) [m] in the foot frame of the foot-frame wrench ``w`` = [F, M] (6,)
    about the foot origin: ``(-M_y / F_z, M_x / F_z)``, or the paper's (14)
    ``(M_y / F_z, -M_x / F_z)`` with ``paper_sign`` (correction 2 undone). Needs F_z != 0."""
    fz = w[2]
    if paper_sign:
        return w[4] / fz, -w[3] / fz
    return -w[4] / fz, w[3] / fz


class FeetGeometry:
    """Contact points, corner layout and support hulls of the [right, left] feet.

    Args:
        foot_points: pair of (n_right, 2) and (n_left, 2) arrays [m], foot frames.

    Attributes:
        counts: (n_right, n_left). total: their sum.
        slices: per foot, its slice of a corner vector (right first).
        hulls: per foot (normals (k,2), offsets (k,), vertices (k,2)) of its hull.
    """

    def __init__(self, foot_points: tuple[np.ndarray, np.ndarray]) -> None:
        self.points = (np.asarray(foot_points[0], float), np.asarray(foot_points[1], float))
        nr, nl = len(self.points[0]), len(self.points[1])
        self.counts = (nr, nl)
        self.total = nr + nl
        self.slices = (slice(0, nr), slice(nr, nr + nl))
        self.hulls = []
        for pts in self.points:
            normals, offsets = hull_halfplanes(pts)
            self.hulls.append((normals, offsets, _hull_vertices(normals, offsets)))
        self._rows = [
            [(float(a), float(b), float(o)) for (a, b), o in zip(h[0], h[1], strict=True)]
            for h in self.hulls
        ]

    def extent(self) -> np.ndarray:
        """(2,) [m] x and y extent of all contact points of both feet."""
        pts = np.concatenate(self.points)
        return pts.max(axis=0) - pts.min(axis=0)

    def outside_hull(self, i: int, p: np.ndarray, tol: float) -> bool:
        """Whether the point ``p`` (2,) [m] lies more than ``tol`` outside foot i's hull."""
        normals, offsets, _ = self.hulls[i]
        return bool(np.any(normals @ p > offsets + tol))

    def project(self, cop: np.ndarray, feet: list[int]) -> np.ndarray:
        """``cop`` (4,) with each listed foot's CoP moved into its contact hull (a copy
        when one moves)."""
        out = cop
        for i in feet:
            x, y = float(cop[2 * i]), float(cop[2 * i + 1])
            if all(a * x + b * y <= o for a, b, o in self._rows[i]):
                continue
            if out is cop:
                out = cop.copy()
            out[2 * i : 2 * i + 2] = project_into_hull(cop[2 * i : 2 * i + 2], *self.hulls[i])
        return out


def check_flags(
    flags: np.ndarray, heights: np.ndarray, max_height_m: float
) -> tuple[tuple[bool, bool], list[str]]:
    """Contact flags (2,) against the kinematics: a flagged foot whose lowest point is
    more than ``max_height_m`` above the other foot's (``heights`` (2,) m) is unloaded.
    Returns the flags used and a note per foot unflagged."""
    out = [bool(flags[0]), bool(flags[1])]
    notes: list[str] = []
    for i in (0, 1):
        if out[i] and heights[i] > max_height_m:
            out[i] = False
            notes.append(high_foot_note(i, float(heights[i]), max_height_m))
    return (out[0], out[1]), notes


def com_share_left(feet_pos_rel_com: np.ndarray) -> float:
    """Share of the load on the left foot implied by where the CoM's ground projection
    lies on the segment from the right foot origin (0) to the left one (1);
    ``feet_pos_rel_com`` (2, 3) [m] world axes."""
    r = feet_pos_rel_com[0, :2]
    d = feet_pos_rel_com[1, :2] - r
    den = float(d @ d)
    return 0.5 if den < 1e-12 else min(max(float(-r @ d) / den, 0.0), 1.0)


def _hull_vertices(normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Vertices (k,2) of the polygon ``normals @ p <= offsets`` (edges in order)."""
    k = len(offsets)
    v = np.empty((k, 2))
    for j in range(k):
        a = np.array([normals[j - 1], normals[j]])
        v[j] = np.linalg.solve(a, [offsets[j - 1], offsets[j]])
    return v
