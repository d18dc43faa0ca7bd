"""Plotting helpers shared by the tools: gait-phase bands behind time series."""

from __future__ import annotations

import numpy as np

from suralp_env.gait import Phase

__all__ = ["PHASE_COLOURS", "phase_bands"]

PHASE_COLOURS = {Phase.DS: "#dddddd", Phase.LS: "#cfe3ff", Phase.RS: "#ffd9cc"}


def phase_bands(ax, t: np.ndarray, phase: np.ndarray, label: bool = True) -> None:
    """Shade DS/LS/RS intervals of ``phase`` (n,) over times ``t`` (n,) on ``ax``."""
    edges = np.flatnonzero(np.diff(phase.astype(int)) != 0) + 1
    starts = np.r_[0, edges]
    ends = np.r_[edges, len(phase) - 1]
    for a, b in zip(starts, ends, strict=True):
        ph = Phase(int(phase[a]))
        ax.axvspan(t[a], t[b], color=PHASE_COLOURS[ph], lw=0, zorder=0)
        if label and t[b] - t[a] > 0.15:
            ax.text(
                0.5 * (t[a] + t[b]),
                1.0,
                ph.name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=7,
            )
