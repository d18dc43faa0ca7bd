"""What `FaultMonitor` is tuned by: its thresholds, the fault kinds, the plan's phases."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suralp_env.params import normalise_fields

__all__ = ["FAULT_KINDS", "FaultMonitorConfig", "time_to_phase_end_s"]

FAULT_KINDS = ("offset", "drift", "frozen", "dropout")
"""Kinds a flag can be given (`wrappers.sensed.SensorFault` kinds)."""

DS, LS, RS = 0, 1, 2  # suralp_env.gait.Phase values


@dataclass(frozen=True)
class FaultMonitorConfig:
    """Thresholds of `FaultMonitor` (SI units; defaults measured, see docs/faults.md).

    Attributes:
        dt_s: sample period, s.
        phase_start_margin_s: a single support's first samples skipped, s (after a
            touchdown the estimate's total force is off for ~50 ms).
        phase_end_margin_s: its last samples skipped, s (the swing foot lands up to
            ~40 ms before the plan says).
        swing_allowance_n: CUSUM allowance of a swing corner's reading, N (above
            the largest bias + noise of a healthy unloaded corner).
        swing_threshold_ns: swing CUSUM alarm level, N*s.
        stance_allowance_n: CUSUM allowance of the stance foot's F_z residual, N
            (above the estimator's bias plus four sensor biases).
        stance_threshold_ns: stance CUSUM alarm level, N*s.
        baseline_windows: the first core single supports of each foot (without an
            alarm) whose mean F_z residual, clipped to +-``baseline_max_n``, becomes
            that foot's baseline (its four sensor biases plus the estimator's bias);
            from then on the CUSUM tests ``r_z - baseline`` with
            ``stance_allowance_learned_n``. 0: never learn.
        baseline_max_n: largest baseline, N (a fault present while learning can hide
            at most this much).
        baseline_max_nm: largest baseline of the moment residuals (M_x, M_y), N*m;
            the corner isolation fits the residual minus the baseline.
        stance_allowance_learned_n: stance CUSUM allowance around a learned baseline, N.
        isolation_min_s: a core single support shorter than this is not used to
            isolate or re-judge, s.
        isolation_window_share: a stance alarm is isolated at the end of the first
            core single support of its foot that it covers by this share; the
            corner is chosen from that whole window's mean wrench residual (the
            paper preset's moment error swings by +-17 N*m within a stance and
            averages to +-2.4 N*m over one).
        residual_std: (F_z N, M_x N*m, M_y N*m) scale of a run's mean wrench
            residual, weighting the corner isolation fit.
        frozen_samples: identical readings in a row that make a frozen sensor.
        frozen_min_n: readings at or below this (an unloaded or dead corner) never
            count as frozen, N.
        dropout_samples: core-stance samples reading 0 that make a dropout.
        dropout_min_load_n: load the estimate must give the corner (and the F_z
            residual must lack) over those samples, N.
        zero_n: a reading at or below this counts as 0, N.
        drift_ratio: a swing detection is a drift (not an offset) if the reading's
            fitted rise over the run exceeds this share of its mean.
        drift_growth_n: a stance-detected offset becomes a drift once a later core
            stance's mean F_z residual has grown by more than this (and by more
            than ``drift_ratio`` of the first), N.
    """

    dt_s: float = 0.001
    phase_start_margin_s: float = 0.05
    phase_end_margin_s: float = 0.06
    swing_allowance_n: float = 15.0
    swing_threshold_ns: float = 1.0
    stance_allowance_n: float = 35.0
    stance_threshold_ns: float = 3.0
    baseline_windows: int = 2
    baseline_max_n: float = 25.0
    baseline_max_nm: float = 5.0
    stance_allowance_learned_n: float = 20.0
    isolation_min_s: float = 0.3
    isolation_window_share: float = 0.3
    residual_std: tuple[float, float, float] = (10.0, 3.0, 4.0)
    frozen_samples: int = 25
    frozen_min_n: float = 0.5
    dropout_samples: int = 50
    dropout_min_load_n: float = 40.0
    zero_n: float = 1e-6
    drift_ratio: float = 0.25
    drift_growth_n: float = 20.0

    def __post_init__(self) -> None:
        for name in (
            "dt_s",
            "swing_allowance_n",
            "swing_threshold_ns",
            "stance_allowance_n",
            "stance_threshold_ns",
            "dropout_min_load_n",
            "drift_ratio",
            "isolation_min_s",
            "isolation_window_share",
            "baseline_max_n",
            "baseline_max_nm",
            "stance_allowance_learned_n",
            "drift_growth_n",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"FaultMonitorConfig.{name} must be finite and > 0, got {v}")
        for name in ("phase_start_margin_s", "phase_end_margin_s", "frozen_min_n", "zero_n"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"FaultMonitorConfig.{name} must be finite and >= 0, got {v}")
        if int(self.baseline_windows) < 0:
            raise ValueError("FaultMonitorConfig.baseline_windows must be >= 0")
        for name in ("frozen_samples", "dropout_samples"):
            if int(getattr(self, name)) < 2:
                raise ValueError(f"FaultMonitorConfig.{name} must be >= 2")
        normalise_fields(self, {"residual_std": (3,)})
        if not all(s > 0 for s in self.residual_std):
            raise ValueError(f"residual_std must be 3 values > 0, got {self.residual_std}")


def time_to_phase_end_s(phase: np.ndarray, dt_s: float) -> np.ndarray:
    """Time left in the current planned phase at each sample of a plan.

    Args:
        phase: (n,) planned phase per sample (0 DS, 1 LS, 2 RS).
        dt_s: sample period, s.

    Returns:
        (n,) s; the last phase of the plan counts as ending after its last sample.
    """
    p = np.asarray(phase)
    if p.ndim != 1 or len(p) == 0:
        raise ValueError(f"phase must be a non-empty (n,) array, got shape {p.shape}")
    left = np.zeros(len(p))
    for i in range(len(p) - 2, -1, -1):
        left[i] = left[i + 1] + dt_s if p[i] == p[i + 1] else 0.0
    return left
