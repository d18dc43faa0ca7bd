"""Linear constraint sets on one foot's contact wrench, as rows ``G w <= 0``.

``w`` (6,) = [F (3) N, M (3) N*m] is the ground reaction on the foot, expressed in the
foot frame (x toward the toe, y left, z the sole normal) with M about the foot-frame
origin. Every set is a homogeneous cone (right-hand side 0), so ``w = 0`` is always
feasible. The QP builder maps the rows to world axes with the foot rotation.

Sets:
  * :func:`friction_pyramid` -- the paper's (10): ``|F_x|, |F_y| <= mu F_z``, ``F_z >= 0``.
  * :func:`cop_hull` -- the CoP ``(-M_y/F_z, M_x/F_z)`` inside the hull of the contact
    points (our correction of (9), paper-notes item 3).
  * :func:`cop_symmetric_box` -- the paper's literal (9): a box of +-delta/2 about the
    foot origin (kept behind ``symmetric_cop_box=True`` to show its effect).
  * :func:`contact_wrench_cone` -- the full contact wrench cone of a rectangular foot
    (Caron, Pham, Nakamura, ICRA 2015), which adds the yaw-moment bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError
from .geometry import axis_aligned_rectangle, hull_halfplanes


@dataclass(frozen=True)
class ConstraintRows:
    """Rows ``matrix @ w <= 0`` on a foot wrench w (6,) in the foot frame.

    Attributes:
        matrix: (k, 6) row coefficients (N and N*m mixed; rows are homogeneous).
        names: k row names, e.g. ``"friction_x+"``, ``"cop_edge2"``, ``"yaw_max_pp"``.
    """

    matrix: np.ndarray
    names: tuple[str, ...]

    def __add__(self, other: ConstraintRows) -> ConstraintRows:
        return ConstraintRows(np.vstack([self.matrix, other.matrix]), self.names + other.names)


def friction_pyramid(mu: float) -> ConstraintRows:
    """Paper (10): ``+-F_x <= mu F_z``, ``+-F_y <= mu F_z``, ``-F_z <= 0`` (5 rows)."""
    if not mu > 0:
        raise ConfigError(f"friction coefficient must be > 0, got {mu}")
    g = np.zeros((5, 6))
    g[0, [0, 2]] = 1.0, -mu
    g[1, [0, 2]] = -1.0, -mu
    g[2, [1, 2]] = 1.0, -mu
    g[3, [1, 2]] = -1.0, -mu
    g[4, 2] = -1.0
    return ConstraintRows(g, ("friction_x+", "friction_x-", "friction_y+", "friction_y-", "fz>=0"))


def cop_hull(contact_points: np.ndarray) -> ConstraintRows:
    """CoP inside the convex hull of ``contact_points`` (n,2) [m], foot frame.

    Each hull edge ``a . p <= b`` with ``p = (-M_y/F_z, M_x/F_z)`` and ``F_z > 0`` becomes
    ``-a_x M_y + a_y M_x - b F_z <= 0``.
    """
    normals, offsets = hull_halfplanes(contact_points)
    g = np.zeros((len(offsets), 6))
    g[:, 2] = -offsets
    g[:, 3] = normals[:, 1]
    g[:, 4] = -normals[:, 0]
    return ConstraintRows(g, tuple(f"cop_edge{k + 1}" for k in range(len(offsets))))


def cop_symmetric_box(size_x: float, size_y: float) -> ConstraintRows:
    """Paper (9) literally: ``|-M_y/F_z| <= delta_x/2``, ``|M_x/F_z| <= delta_y/2``.

    Args:
        size_x, size_y: the foot dimensions delta_x, delta_y [m] (box centred on the
            foot origin, not on the contact points).
    """
    hx, hy = size_x / 2.0, size_y / 2.0
    g = np.zeros((4, 6))
    g[0, [2, 4]] = -hx, -1.0  # -M_y <= hx F_z
    g[1, [2, 4]] = -hx, 1.0  # M_y <= hx F_z
    g[2, [2, 3]] = -hy, 1.0  # M_x <= hy F_z
    g[3, [2, 3]] = -hy, -1.0  # -M_x <= hy F_z
    return ConstraintRows(g, ("cop_x_max", "cop_x_min", "cop_y_max", "cop_y_min"))


def contact_wrench_cone(contact_points: np.ndarray, mu: float) -> ConstraintRows:
    """Full contact wrench cone of a rectangular foot (Caron, Pham, Nakamura 2015).

    With the wrench (f, tau) taken about the rectangle centre c, half-sizes X, Y and the
    four-sided friction pyramid at each corner, the cone is (their Theorem 1)::

        |f_x| <= mu f_z,  |f_y| <= mu f_z,  |tau_x| <= Y f_z,  |tau_y| <= X f_z,
        tau_min <= tau_z <= tau_max,
        tau_min = -mu (X + Y) f_z + |Y f_x - mu tau_x| + |X f_y - mu tau_y|,
        tau_max = +mu (X + Y) f_z - |Y f_x + mu tau_x| - |X f_y + mu tau_y|.

    The moment about the foot origin is ``M = tau + c x f``; the rows below act on
    ``w = [f, M]`` by substituting ``tau = M - c x f`` (17 rows with ``f_z >= 0``).

    Args:
        contact_points: (n,2) [m] in the foot frame; their hull must be an axis-aligned
            rectangle.
        mu: friction coefficient.

    Raises:
        ConfigError: the hull of the contact points is not an axis-aligned rectangle.
    """
    rect = axis_aligned_rectangle(contact_points)
    if rect is None:
        raise ConfigError("the contact wrench cone needs contact points spanning a rectangle")
    (cx, cy), hx, hy = rect
    rows, names = [], []
    # rows on u = [f_x, f_y, f_z, tau_x, tau_y, tau_z] (about the centre)
    for s, tag in ((1.0, "+"), (-1.0, "-")):
        rows.append([s, 0, -mu, 0, 0, 0])
        names.append(f"friction_x{tag}")
        rows.append([0, s, -mu, 0, 0, 0])
        names.append(f"friction_y{tag}")
        rows.append([0, 0, -hy, s, 0, 0])
        names.append(f"cop_y_{'max' if s > 0 else 'min'}")
        rows.append([0, 0, -hx, 0, s, 0])
        names.append(f"cop_x_{'min' if s > 0 else 'max'}")
    rows.append([0, 0, -1.0, 0, 0, 0])
    names.append("fz>=0")
    for s1, t1 in ((1.0, "p"), (-1.0, "m")):
        for s2, t2 in ((1.0, "p"), (-1.0, "m")):
            # tau_min <= tau_z:  -mu(X+Y) f_z + s1 (Y f_x - mu tau_x) + s2 (X f_y - mu tau_y)
            #                    - tau_z <= 0
            rows.append([s1 * hy, s2 * hx, -mu * (hx + hy), -s1 * mu, -s2 * mu, -1.0])
            names.append(f"yaw_min_{t1}{t2}")
            # tau_z <= tau_max:  -mu(X+Y) f_z + s1 (Y f_x + mu tau_x) + s2 (X f_y + mu tau_y)
            #                    + tau_z <= 0
            rows.append([s1 * hy, s2 * hx, -mu * (hx + hy), s1 * mu, s2 * mu, 1.0])
            names.append(f"yaw_max_{t1}{t2}")
    u_rows = np.asarray(rows, dtype=float)
    # u = T w with tau = M - c x f, c = (cx, cy, 0):  c x f = (cy f_z, -cx f_z, cx f_y - cy f_x)
    t = np.eye(6)
    t[3, 2] = -cy
    t[4, 2] = cx
    t[5, 0] = cy
    t[5, 1] = -cx
    return ConstraintRows(u_rows @ t, tuple(names))


def foot_constraints(
    contact_points: np.ndarray,
    mu: float,
    kind: str = "pyramid-cop",
    symmetric_box_size: tuple[float, float] | None = None,
) -> ConstraintRows:
    """The constraint set named ``kind`` for one foot.

    Args:
        contact_points: (n,2) [m] foot frame.
        mu: friction coefficient.
        kind: ``"pyramid-cop"`` (paper (9)+(10), CoP in the contact hull) or ``"cwc"``.
        symmetric_box_size: if given (delta_x, delta_y) [m], use the paper's literal
            symmetric CoP box instead of the contact hull (``"pyramid-cop"`` only).
    """
    if kind == "pyramid-cop":
        if symmetric_box_size is not None:
            return friction_pyramid(mu) + cop_symmetric_box(*symmetric_box_size)
        return friction_pyramid(mu) + cop_hull(contact_points)
    if kind == "cwc":
        if symmetric_box_size is not None:
            raise ConfigError("symmetric_cop_box applies to the 'pyramid-cop' set only")
        return contact_wrench_cone(contact_points, mu)
    raise ConfigError(f"unknown constraint set {kind!r}; expected 'pyramid-cop' or 'cwc'")
