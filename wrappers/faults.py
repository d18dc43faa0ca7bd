"""Force-sensor fault detection from the estimator's forces: `FaultMonitor`.

`FaultMonitor` compares the sensed corner normal forces with the estimated ones
at 1 kHz and flags faulty sensors (offset, drift, frozen output, dropout). The
residuals use only what the estimator gets right (see ``docs/faults.md``):

* swing test (per corner): in the core of a single support (the plan's phase
  without its first ``phase_start_margin_s`` and last ``phase_end_margin_s``)
  the swing foot carries nothing, so its corners read at most bias + noise. A
  one-sided CUSUM of ``reading - swing_allowance_n`` catches positive offsets
  and drifts on the corner itself;
* stance test (per foot): in the core of a single support the stance foot
  carries the whole robot, whose total normal force the estimator gets from the
  IMU (sum of the 8 estimated corners). A two-sided CUSUM of
  ``r_z = sensed stance-foot F_z - estimated total F_z`` minus a per-foot
  baseline (learned over the foot's first core single supports: its sensors'
  biases plus the estimator's) detects offsets and drifts of either sign; at the
  end of the single support, the window's mean wrench residual (F_z, M_x, M_y)
  minus its baseline is matched against each corner's direction (1, y_c, -x_c)
  to isolate the corner (a whole window, since the paper preset's moment error
  swings by +-17 N*m within one stance);
* frozen test (per corner): ``frozen_samples`` bit-identical readings above
  ``frozen_min_n`` (a live load cell's noise changes its reading almost every
  sample);
* dropout test (per stance corner): the corner reads 0 for ``dropout_samples``
  of core stance while the estimate gives it at least ``dropout_min_load_n`` and
  the stance foot's F_z residual is below ``-dropout_min_load_n`` (readings are
  clipped at 0, so an unloaded corner with a negative bias also reads 0: reading
  0 alone is no fault).

The thresholds are `FaultMonitorConfig` (`wrappers/fault_config.py`); the
wrapper that uses the monitor is `wrappers.FaultTolerantForceObservation`.

Flags latch until `FaultMonitor.reset`. After a flag on a foot its stance test
stops (its F_z residual is no longer clean; the swing, frozen and dropout tests
go on, with the estimate standing in for the flagged corner). Kinds: the swing
test calls a run that rises within itself a drift; an offset whose window-mean
residual keeps growing in later single supports becomes a drift. Double support
is used by the frozen test only (the split between the feet is unobservable).
"""

from __future__ import annotations

import numpy as np

from wrappers.fault_config import (
    FAULT_KINDS,
    LS,
    RS,
    FaultMonitorConfig,
    time_to_phase_end_s,
)

__all__ = ["FAULT_KINDS", "FaultMonitor", "FaultMonitorConfig", "time_to_phase_end_s"]


class _Run:
    """Sums over CUSUM runs (since a statistic last left 0), one run per key.

    Keys index arrays of shape ``keys``; each sample adds t, a residual vector r (d,)
    (its first component is the one tested for a drift) and which corners read 0.
    """

    def __init__(self, keys: tuple[int, ...], d: int, n_zero: int) -> None:
        self.n, self.st, self.stt, self.str0 = (np.zeros(keys) for _ in range(4))
        self.sr = np.zeros(keys + (d,))
        self.zero = np.zeros(keys + (n_zero,))

    def add(self, key, t: float, r: np.ndarray, zero: np.ndarray) -> None:
        self.n[key] += 1
        self.st[key] += t
        self.stt[key] += t * t
        self.sr[key] += r
        self.str0[key] += t * np.asarray(r)[..., 0]
        self.zero[key] += zero

    def clear(self, key) -> None:
        for a in (self.n, self.st, self.stt, self.str0, self.sr, self.zero):
            a[key] = 0.0

    def mean(self, key) -> np.ndarray:
        return self.sr[key] / max(float(self.n[key]), 1.0)

    def is_drift(self, key, ratio: float) -> bool:
        """Does a line fitted to r[0] over the run rise by more than ``ratio`` of its mean?"""
        n = float(self.n[key])
        if n < 3:
            return False
        mt, mr = self.st[key] / n, self.sr[key][0] / n
        var_t = self.stt[key] / n - mt * mt
        if var_t <= 0:
            return False
        slope = (self.str0[key] / n - mt * mr) / var_t
        span = np.sqrt(12.0 * var_t)  # duration of a uniformly sampled run
        return bool(slope * np.sign(mr) * span > ratio * abs(mr))


class FaultMonitor:
    """Flags faulty corner force sensors by comparing them with the estimator.

    Args:
        points: (n, 2) contact points (x, y) in the foot frame, m (same for both feet).
        config: `FaultMonitorConfig`; its defaults if None.

    Attributes (after `update`):
        flags: (2n,) bool, corners flagged faulty [R1..R4, L1..L4].
        kinds: list of 2n kind guesses ("offset", "drift", "frozen", "dropout") or None.
        detected_at_s: (2n,) sample time of each flag, s (NaN if not flagged).
        invalid_samples: samples skipped because a reading or estimate was not finite.
    """

    def __init__(self, points: np.ndarray, config: FaultMonitorConfig | None = None) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
            raise ValueError(f"points must be (n >= 3, 2), got shape {pts.shape}")
        self.points = pts
        self.n = len(pts)
        self.config = config if config is not None else FaultMonitorConfig()
        # direction of a unit corner fault in the foot wrench residual (F_z, M_x, M_y)
        self.directions = np.stack([np.ones(self.n), pts[:, 1], -pts[:, 0]], axis=1)
        self.reset()

    def reset(self) -> None:
        """Clear every flag and test statistic (call at each episode start)."""
        m = 2 * self.n
        self.flags = np.zeros(m, dtype=bool)
        self.kinds: list[str | None] = [None] * m
        self.detected_at_s = np.full(m, np.nan)
        self.invalid_samples = 0
        self._prev = np.full(m, np.nan)
        self._same = np.zeros(m)
        self._g_swing = np.zeros(m)
        self._swing_run = _Run((m,), 1, 1)
        self._g_stance = np.zeros((2, 2))  # [foot, positive/negative] CUSUMs
        self._pending = np.full(2, -1)  # per foot: sign of an alarm awaiting isolation
        self._baseline = np.zeros((2, 3))  # per foot: fault-free mean wrench residual
        self._baseline_sum = np.zeros((2, 3))
        self._baseline_count = np.zeros(2, dtype=int)
        self._zero = np.zeros(m)
        self._zero_est = np.zeros(m)
        self._zero_rz = np.zeros(m)
        self._phase = -1
        self._since_s = 0.0
        self._core_foot = -1
        # sums over the current core single support
        self._win_r = np.zeros(3)  # stance foot's wrench residual
        self._win_rz_raw = 0.0  # its r_z from the readings alone (no stand-in)
        self._win_zero = np.zeros(self.n)  # stance corners reading 0
        self._win_swing = np.zeros(self.n)  # swing corners' readings
        self._win_n = self._win_alarm = 0  # samples; samples with an alarm pending
        self._mag0 = np.full(m, np.nan)  # fault size when flagged as an offset, N

    def update(
        self,
        sensed: np.ndarray,
        estimated: np.ndarray,
        phase: np.ndarray,
        t_s: np.ndarray,
        time_to_phase_end: np.ndarray | None = None,
    ) -> np.ndarray:
        """Feed k consecutive 1 kHz samples; return `flags`.

        Args:
            sensed: (k, 2n) sensor readings [R1..R4, L1..L4], N.
            estimated: (k, 2n) estimated corner forces, N.
            phase: (k,) planned phase (0 DS, 1 LS, 2 RS).
            t_s: (k,) sample times, s.
            time_to_phase_end: (k,) s left in the planned phase (`time_to_phase_end_s`);
                None: no end margin (use a larger start margin then).

        Returns:
            (2n,) bool flags (the `flags` attribute). Non-finite samples are skipped.
        """
        s = np.atleast_2d(np.asarray(sensed, dtype=float))
        e = np.atleast_2d(np.asarray(estimated, dtype=float))
        ph = np.atleast_1d(np.asarray(phase))
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        k = len(s)
        if s.shape[1] != 2 * self.n or e.shape != s.shape:
            raise ValueError(
                f"sensed and estimated must be (k, {2 * self.n}), got {s.shape} and {e.shape}"
            )
        if ph.shape != (k,) or t.shape != (k,):
            raise ValueError(f"phase and t_s must be ({k},), got {ph.shape} and {t.shape}")
        left = (
            np.full(k, np.inf)
            if time_to_phase_end is None
            else np.atleast_1d(np.asarray(time_to_phase_end, dtype=float))
        )
        if left.shape != (k,):
            raise ValueError(f"time_to_phase_end must be ({k},), got {left.shape}")
        for i in range(k):
            self._sample(s[i], e[i], int(ph[i]), float(t[i]), float(left[i]))
        return self.flags

    # --- one sample --------------------------------------------------------------
    def _flag(self, corner: int, kind: str, t: float) -> None:
        if not self.flags[corner]:
            self.flags[corner] = True
            self.kinds[corner] = kind
            self.detected_at_s[corner] = t

    def _sample(self, s: np.ndarray, e: np.ndarray, p: int, t: float, left: float) -> None:
        cfg = self.config
        if p != self._phase:
            self._phase, self._since_s = p, 0.0
        else:
            self._since_s += cfg.dt_s
        if not (np.isfinite(s).all() and np.isfinite(e).all()):
            self.invalid_samples += 1
            self._same[:] = 0
            return
        # frozen: bit-identical loaded readings
        same = (s == self._prev) & (s > cfg.frozen_min_n)
        self._same = np.where(same, self._same + 1, 0)
        self._prev = s.copy()
        for c in np.flatnonzero(self._same >= cfg.frozen_samples - 1):
            self._flag(int(c), "frozen", t)
        core = (
            p in (LS, RS)
            and self._since_s >= cfg.phase_start_margin_s
            and left >= cfg.phase_end_margin_s
        )
        st = 1 if p == LS else 0
        if self._core_foot >= 0 and (not core or st != self._core_foot):
            self._end_window(self._core_foot, t)
        if not core:
            self._core_foot = -1
            return
        self._core_foot = st
        sw = 1 - st
        used = np.where(self.flags, e, s)  # flagged corners: the estimate stands in
        self._swing_test(s, sw, t)
        self._stance_test(s, used, e, st, t)

    def _swing_test(self, s: np.ndarray, sw: int, t: float) -> None:
        cfg, n = self.config, self.n
        g, run = self._g_swing, self._swing_run
        for c in range(sw * n, (sw + 1) * n):
            g[c] = max(0.0, g[c] + (s[c] - cfg.swing_allowance_n) * cfg.dt_s)
            if g[c] <= 0:
                run.clear(c)
                continue
            run.add(c, t, s[c : c + 1], s[c : c + 1] <= cfg.zero_n)
            if g[c] > cfg.swing_threshold_ns and not self.flags[c]:
                self._flag(c, "drift" if run.is_drift(c, cfg.drift_ratio) else "offset", t)
                self._mag0[c] = run.mean(c)[0]
                g[c] = 0.0
                run.clear(c)

    def _stance_test(
        self, s: np.ndarray, used: np.ndarray, e: np.ndarray, st: int, t: float
    ) -> None:
        cfg, n = self.config, self.n
        sl = slice(st * n, (st + 1) * n)
        d = used[sl] - e[sl]
        rz = used[sl].sum() - e.sum()
        zero = s[sl] <= cfg.zero_n
        self._win_r += (rz, d @ self.points[:, 1], -(d @ self.points[:, 0]))
        self._win_rz_raw += s[sl].sum() - e.sum()
        self._win_n += 1
        self._win_zero += zero
        self._win_swing += s[(1 - st) * n : (2 - st) * n]
        g = self._g_stance[st]
        # one stance-isolated fault per foot: after a flag its residual is no longer clean
        if self._pending[st] >= 0:
            self._win_alarm += 1
        elif not self.flags[sl].any():
            learned = self._baseline_count[st] >= cfg.baseline_windows > 0
            k = cfg.stance_allowance_learned_n if learned else cfg.stance_allowance_n
            x = rz - self._baseline[st, 0]
            for j, sign in ((0, 1.0), (1, -1.0)):
                g[j] = max(0.0, g[j] + (sign * x - k) * cfg.dt_s)
                if g[j] > cfg.stance_threshold_ns and self._pending[st] < 0:
                    self._pending[st] = j
                    self._win_alarm = 1
        # dropout: a stance corner reads 0 where the estimate and the foot's F_z
        # residual say it carries load
        z, ze, zr = self._zero[sl], self._zero_est[sl], self._zero_rz[sl]
        z[:] = np.where(zero, z + 1, 0)
        ze[:] = np.where(zero, ze + e[sl], 0.0)
        zr[:] = np.where(zero, zr + rz, 0.0)
        cnt = np.maximum(z, 1)
        hit = (
            (z >= cfg.dropout_samples)
            & (ze / cnt >= cfg.dropout_min_load_n)
            & (zr / cnt <= -cfg.dropout_min_load_n)
            & ~self.flags[sl]
        )
        for c in np.flatnonzero(hit):
            self._flag(st * n + int(c), "dropout", t)

    def _end_window(self, st: int, t: float) -> None:
        """End of a core stance of foot ``st``: isolate a pending alarm with the
        window's mean wrench residual; re-judge offset vs drift of earlier flags."""
        cfg, n = self.config, self.n
        cnt = max(self._win_n, 1.0)
        r = self._win_r / cnt
        rz_raw = self._win_rz_raw / cnt - self._baseline[st, 0]
        self._win_rz_raw = 0.0
        swing = self._win_swing / cnt
        zero = self._win_zero / cnt
        alarm = self._win_alarm
        self._win_r[:], self._win_swing[:], self._win_zero[:] = 0.0, 0.0, 0.0
        self._win_n = self._win_alarm = 0
        if cnt < cfg.isolation_min_s / cfg.dt_s:
            return
        if self.flags[st * n : (st + 1) * n].any():  # e.g. a dropout flag explains it
            self._pending[st] = -1
        elif self._pending[st] < 0 and self._baseline_count[st] < cfg.baseline_windows:
            self._baseline_sum[st] += r
            self._baseline_count[st] += 1
            b = self._baseline_sum[st] / self._baseline_count[st]
            lim = np.array([cfg.baseline_max_n, cfg.baseline_max_nm, cfg.baseline_max_nm])
            self._baseline[st] = np.clip(b, -lim, lim)
        j = int(self._pending[st])
        if j >= 0 and alarm >= cfg.isolation_window_share * cnt:
            self._pending[st] = -1
            self._g_stance[st] = 0.0
            self._isolate(st, r - self._baseline[st], zero, t)
        # an offset whose residual keeps growing is a drift
        for c, now in zip(range(st * n, (st + 1) * n), np.full(n, rz_raw), strict=True):
            self._judge_drift(c, now)
        for c, now in zip(range((1 - st) * n, (2 - st) * n), swing, strict=True):
            self._judge_drift(c, now)

    def _judge_drift(self, c: int, now: float) -> None:
        cfg = self.config
        m0 = self._mag0[c]
        if self.kinds[c] == "offset" and np.isfinite(m0):
            growth = (now - m0) * np.sign(m0)
            if growth > max(cfg.drift_growth_n, cfg.drift_ratio * abs(m0)):
                self.kinds[c] = "drift"

    def _isolate(self, st: int, r: np.ndarray, zero: np.ndarray, t: float) -> None:
        """Flag the corner of foot ``st`` whose direction best explains the mean wrench
        residual ``r`` (F_z N, M_x N*m, M_y N*m); ``zero``: share of 0 readings."""
        cfg, n = self.config, self.n
        w = 1.0 / np.square(cfg.residual_std)
        dw = self.directions * w
        a = (dw @ r) / np.einsum("ij,ij->i", dw, self.directions)
        res = r[None, :] - a[:, None] * self.directions
        cost = np.einsum("ij,j,ij->i", res, w, res)
        ok = (np.sign(a) == np.sign(r[0])) & ~self.flags[st * n : (st + 1) * n]
        if not ok.any():
            return
        c = int(np.argmin(np.where(ok, cost, np.inf)))
        self._flag(st * n + c, "dropout" if zero[c] >= 0.95 else "offset", t)
        self._mag0[st * n + c] = r[0]
