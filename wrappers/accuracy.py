"""`EstimationAccuracy`: the estimator's error against the truth, accumulated per episode."""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np

from suralp_env.stepinfo import substeps
from wrappers.features import cop_from_corner_forces

ACCURACY_KEYS = (
    "est_corner_rmse_n",
    "est_corner_rmse_pct_mg",
    "est_fz_rmse_right_n",
    "est_fz_rmse_left_n",
    "est_cop_rmse_ss_mm",
    "est_failure_share",
    "est_samples",
    "est_corner_rmse_quiet_n",
    "est_quiet_share",
)
"""Scalar info keys (running values for the episode so far, at every step); pass them
to ``stable_baselines3.common.monitor.Monitor(info_keywords=ACCURACY_KEYS)``."""


class EstimationAccuracy(gym.Wrapper):
    """Accumulates, over each episode, the error of an `EstimatedForceObservation`.

    Every 1 kHz substep counts. Reported in every step's ``info`` as the episode's
    running values (so the final step, however the episode ends, holds the
    episode's figures), under `ACCURACY_KEYS`:

    - ``est_corner_rmse_n``: RMSE over all corners and samples, N (and in % of m g);
    - ``est_fz_rmse_right_n`` / ``_left_n``: RMSE of each foot's total normal force, N;
    - ``est_cop_rmse_ss_mm``: CoP RMSE of the stance foot in planned single support
      (where that foot carries load), mm;
    - ``est_failure_share``: share of samples with ``found=False``;
    - ``est_samples``: samples counted;
    - ``est_corner_rmse_quiet_n``: the corner RMSE over the samples the estimator's
      model covers: outside every trunk push and the ``push_settle_s`` after it
      (an external force the IMU sees as if the feet pushed), and, once an episode
      ends in a fall, outside its last ``fall_margin_s`` (tipping over the sole
      edge, the trunk hitting the floor; rounded up to whole control steps).
      ``est_quiet_share``: the share of samples it counts. NaN while no sample
      counts.
    """

    def __init__(
        self, env: gym.Env, push_settle_s: float = 0.2, fall_margin_s: float = 0.5
    ) -> None:
        super().__init__(env)
        if push_settle_s < 0 or fall_margin_s < 0:
            raise ValueError(
                f"push_settle_s and fall_margin_s must be >= 0, got {push_settle_s}, "
                f"{fall_margin_s}"
            )
        inner = env.unwrapped
        self.points = np.asarray(inner.robot.contact_points_in_foot, dtype=float)
        dt = float(inner.robot.timestep_s)
        self._settle = int(round(push_settle_s / dt))
        self._margin = int(round(fall_margin_s / dt))
        self._zero()

    def _zero(self) -> None:
        self._quiet_sq = 0.0
        self._quiet_n = 0
        self._last_push = -(2**62)  # sample index of the latest pushed sample
        # (squared error, samples kept, samples) of the steps covering the last margin
        self._recent: deque[tuple[float, int, int]] = deque()
        self._recent_n = 0
        self._sq_corner = 0.0
        self._sq_fz = np.zeros(2)
        self._sq_cop = 0.0
        self._n = 0
        self._n_cop = 0
        self._failures = 0

    def reset(self, **kwargs):
        self._zero()
        out = self.env.reset(**kwargs)
        physics = self.env.unwrapped.physics  # mass is known after reset (payload)
        self.mg = physics.total_mass * float(np.linalg.norm(physics.gravity))
        return out

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        sub = substeps(self.env)
        if "estimated_corner_forces_substeps" in sub:
            est = sub["estimated_corner_forces_substeps"]
            true = sub["truth"]["corner_forces"]
            k = est.shape[0]
            sq = np.sum((est - true) ** 2, axis=1)
            self._sq_corner += float(np.sum(sq))
            self._count_quiet(sq, sub["truth"].get("push_force"))
            n = self.points.shape[0]
            fz_e = est.reshape(k, 2, n).sum(axis=2)
            fz_t = true.reshape(k, 2, n).sum(axis=2)
            self._sq_fz += np.sum((fz_e - fz_t) ** 2, axis=0)
            phase = sub["planned_phase"]
            stance = np.where(phase == 1, 1, 0)  # LS: left foot (1) stands; RS: right (0)
            ss = (phase != 0) & (fz_t[np.arange(k), stance] > 20.0)
            if ss.any():
                cop_e = cop_from_corner_forces(est[ss], self.points).reshape(-1, 2, 2)
                cop_t = sub["truth"]["cop_in_foot"][ss].reshape(-1, 2, 2)
                idx = np.arange(ss.sum())
                d = cop_e[idx, stance[ss]] - cop_t[idx, stance[ss]]
                self._sq_cop += float(np.sum(d**2))
                self._n_cop += int(ss.sum())
            self._n += k
            self._failures += int(info.get("estimator_failures", 0))
        if terminated and (info.get("fell") or info.get("diverged")):
            # the fall itself is outside the model: drop the last fall_margin_s
            for sq_step, n_kept, _k in self._recent:
                self._quiet_sq -= sq_step
                self._quiet_n -= n_kept
            self._recent.clear()
            self._recent_n = 0
        info.update(self.metrics())
        return obs, reward, terminated, truncated, info

    def _count_quiet(self, sq: np.ndarray, push: np.ndarray | None) -> None:
        """Count this step's per-sample squared errors (k,) outside the push windows."""
        k = sq.shape[0]
        idx = self._n + np.arange(k)
        if push is None:
            last = np.full(k, self._last_push)
        else:
            pushed = np.any(np.asarray(push) != 0.0, axis=1)
            last = np.maximum.accumulate(np.where(pushed, idx, self._last_push))
            last = np.maximum(last, self._last_push)
            self._last_push = int(last[-1])
        keep = idx - last > self._settle
        step = (float(np.sum(sq[keep])), int(np.sum(keep)), k)
        self._quiet_sq += step[0]
        self._quiet_n += step[1]
        self._recent.append(step)
        self._recent_n += k
        while self._recent and self._recent_n - self._recent[0][2] >= self._margin:
            self._recent_n -= self._recent.popleft()[2]

    def metrics(self) -> dict[str, float]:
        """The episode's figures so far (see the class docstring)."""
        n = max(self._n, 1)
        corner = float(np.sqrt(self._sq_corner / (n * 2 * self.points.shape[0])))
        fz = np.sqrt(self._sq_fz / n)
        return {
            "est_corner_rmse_n": corner,
            "est_corner_rmse_pct_mg": 100.0 * corner / self.mg,
            "est_fz_rmse_right_n": float(fz[0]),
            "est_fz_rmse_left_n": float(fz[1]),
            "est_cop_rmse_ss_mm": 1e3 * float(np.sqrt(self._sq_cop / max(self._n_cop, 1))),
            "est_failure_share": self._failures / n,
            "est_samples": float(self._n),
            "est_corner_rmse_quiet_n": (
                float(np.sqrt(self._quiet_sq / (self._quiet_n * 2 * self.points.shape[0])))
                if self._quiet_n > 0
                else float("nan")
            ),
            "est_quiet_share": self._quiet_n / n,
        }
