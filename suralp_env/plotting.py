"""Plotting helpers shared by the tools: gait phases, force axes, the corner numbering.

Every figure of the project draws its time series over the same shaded phase
bands, spelled out in a legend placed off the data, and every corner-force
axis uses the same limits rule (`corner_force_ylim`), so a truth figure and an
estimate figure can be compared at a glance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from suralp_env.gait import Phase

__all__ = [
    "FLIGHT",
    "PHASE_COLOURS",
    "PHASE_NAMES",
    "corner_force_ylim",
    "phase_bands",
    "phase_legend_handles",
    "phases_from_contact",
    "plot_corner_numbering",
]

FLIGHT = -1
"""Phase code of a sample with neither foot in contact (`phases_from_contact`)."""

PHASE_COLOURS = {Phase.DS: "#dddddd", Phase.LS: "#cfe3ff", Phase.RS: "#ffd9cc", FLIGHT: "#fff3b0"}
PHASE_NAMES = {
    Phase.DS: "double support",
    Phase.LS: "left foot alone",
    Phase.RS: "right foot alone",
    FLIGHT: "no foot down",
}


def phases_from_contact(contact: np.ndarray) -> np.ndarray:
    """Phase codes (n,) int from contact flags (n, 2) bool [right, left].

    Both feet: `Phase.DS`; left only: `Phase.LS`; right only: `Phase.RS`;
    neither: `FLIGHT`.
    """
    c = np.asarray(contact, dtype=bool)
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"contact must be (n, 2) [right, left], got shape {c.shape}")
    out = np.full(len(c), FLIGHT, dtype=int)
    out[c[:, 0] & c[:, 1]] = Phase.DS
    out[~c[:, 0] & c[:, 1]] = Phase.LS
    out[c[:, 0] & ~c[:, 1]] = Phase.RS
    return out


def phase_bands(ax, t: np.ndarray, phase: np.ndarray) -> set[int]:
    """Shade the phase intervals of ``phase`` (n,) over times ``t`` (n,) s on ``ax``.

    ``phase`` holds `Phase` values (or `FLIGHT`). Returns the codes drawn, for
    `phase_legend_handles`.
    """
    phase = np.asarray(phase).astype(int)
    edges = np.flatnonzero(np.diff(phase) != 0) + 1
    starts = np.r_[0, edges]
    ends = np.r_[edges, len(phase) - 1]
    for a, b in zip(starts, ends, strict=True):
        ax.axvspan(t[a], t[b], color=PHASE_COLOURS[int(phase[a])], lw=0, zorder=0)
    return {int(p) for p in np.unique(phase)}


def phase_legend_handles(codes: set[int], source: str) -> list:
    """Legend patches for the phase codes drawn, titled by where they came from.

    Args:
        codes: phase codes returned by `phase_bands`.
        source: e.g. "planned" or "estimated": which contact states were shaded.
    """
    from matplotlib.patches import Patch

    order = [Phase.DS, Phase.LS, Phase.RS, FLIGHT]
    return [
        Patch(color=PHASE_COLOURS[c], label=f"{source}: {PHASE_NAMES[c]}")
        for c in order
        if int(c) in codes
    ]


def corner_force_ylim(true: np.ndarray, *estimates: np.ndarray) -> tuple[float, float]:
    """Y-limits [N] for corner normal forces: the truth's peak + 10%, up to the next 100 N.

    The rule depends on the true forces only, so a figure of the truth and one of
    any estimate of the same walk get the same axis; an estimate that goes beyond
    it widens the axis (it is never clipped).
    """
    top = 100.0 * np.ceil(1.1 * float(np.nanmax(true)) / 100.0)
    bottom = -0.05 * top
    for e in estimates:
        top = max(top, 1.02 * float(np.nanmax(e)))
        bottom = min(bottom, 1.02 * float(np.nanmin(e)))
    return bottom, top


def plot_corner_numbering(points: np.ndarray, path: str | Path) -> None:
    """Draw both soles from above with their corners numbered as in every array.

    Args:
        points: (k, 2) or (2, k, 2) contact points in each foot's frame [m], x forward,
            y left ([right, left] for the 3-d form).
        path: the PNG to write.
    """
    import matplotlib.pyplot as plt

    p = np.asarray(points, dtype=float)
    p = np.stack([p, p]) if p.ndim == 2 else p
    if p.ndim != 3 or p.shape[0] != 2 or p.shape[2] != 2:
        raise ValueError(f"points must be (k, 2) or (2, k, 2), got shape {p.shape}")
    k = p.shape[1]
    fig, ax = plt.subplots(figsize=(5.2, 4.2), layout="constrained")
    offsets = {"R": -0.16, "L": 0.16}  # feet drawn side by side, y left
    for foot, (name, dy) in enumerate(offsets.items()):
        pts = p[foot] + np.array([0.0, dy])
        centre = pts.mean(axis=0)
        ang = np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0])
        hull = pts[np.argsort(ang)]
        ax.fill(hull[:, 1], hull[:, 0], color="#e8e8e8", ec="0.3", lw=1.0)
        for c in range(k):
            y, x = pts[c, 1], pts[c, 0]
            ax.plot(y, x, "o", color="tab:blue", ms=6)
            ax.annotate(f"{name}{c + 1}", (y, x), textcoords="offset points",
                        xytext=(9 * np.sign(y - centre[1]) or 9, 9 * np.sign(x - centre[0]) or 9),
                        ha="center", va="center", fontsize=10)  # fmt: skip
        label = f"{('right', 'left')[foot]} sole\nindex {foot * k}..{foot * k + k - 1}"
        ax.text(centre[1], centre[0], label, ha="center", va="center", fontsize=8)
    x_top = float(p[..., 0].max())
    ax.annotate("", xy=(0.0, 0.6 * x_top), xytext=(0.0, -0.2 * x_top),
                arrowprops={"arrowstyle": "->", "lw": 1.2})  # fmt: skip
    ax.text(0.0, 0.65 * x_top, "forward\n(+x)", ha="center", va="bottom", fontsize=8)
    span = float(np.abs(p[..., 0]).max())
    ax.set_ylim(-1.35 * span, 1.35 * span)
    ax.invert_xaxis()  # +y to the left, as seen from above
    ax.set_aspect("equal")
    ax.set_xlabel("y [m] (seen from above: +y to the left)")
    ax.set_ylabel("x [m]")
    ax.set_title(f"Corner order of every force array: [R1..R{k}, L1..L{k}]", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
