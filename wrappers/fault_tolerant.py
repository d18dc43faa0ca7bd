"""`FaultTolerantForceObservation`: sensed forces checked against the estimate.

The force-sensor defect detection the paper's conclusion proposes, as an
observation wrapper; the monitor itself is `wrappers.faults.FaultMonitor`
(method and measured figures in ``docs/faults.md``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from suralp_env.stepinfo import substeps
from wrappers.estimated import EstimatedForceObservation
from wrappers.faults import FaultMonitor, FaultMonitorConfig, time_to_phase_end_s
from wrappers.features import MIN_FOOT_FORCE_N, cop_from_corner_forces
from wrappers.sensed import ForceSensorModel, SensorForceObservation


class FaultTolerantForceObservation(SensorForceObservation):
    """Sensed force features, checked against the estimator and repaired on a fault.

    Reads the corner sensors like `SensorForceObservation` (same observation layout),
    runs the estimator at 1 kHz through an inner `EstimatedForceObservation`
    (used only for its estimator loop; it adds its ``estimated_*`` info keys), feeds
    both to a `FaultMonitor`, and with ``substitute=True`` appends the estimate in
    place of each flagged (or non-finite) corner reading, the CoP recomputed with
    `cop_from_corner_forces`.

    Args:
        env: a ``SuralpWalk-v0`` env (possibly wrapped).
        sensor_model: `ForceSensorModel`; default `ForceSensorModel.realistic()`.
        estimator_config: `EstimatorConfig` or preset name for the estimator.
        substitute: replace flagged corners by the estimate in the observation.
        monitor_config: `FaultMonitorConfig` (its ``dt_s`` is set from the env).
        include_contact: also append contact flags [right, left].

    Info keys added (besides those of the two wrappers it builds on):
    ``fault_flags`` (8,) bool, ``fault_kinds`` list of 8 str or None,
    ``fault_detected_at_s`` (8,) s (NaN: not flagged), ``fault_tolerant_corner_forces``
    (8,) N and ``fault_tolerant_cop`` (4,) m (what was appended; the raw readings
    stay in the per-substep ``sensed_corner_forces``), ``fault_monitor_invalid_samples``
    (int).
    """

    def __init__(
        self,
        env: gym.Env,
        sensor_model: ForceSensorModel | None = None,
        estimator_config="paper",
        *,
        substitute: bool = True,
        monitor_config: FaultMonitorConfig | None = None,
        include_contact: bool = False,
    ) -> None:
        super().__init__(env, sensor_model, include_contact=include_contact)
        self.estimated = EstimatedForceObservation(env, estimator_config)
        self.substitute = bool(substitute)
        dt = env.unwrapped.robot.timestep_s
        cfg = monitor_config if monitor_config is not None else FaultMonitorConfig()
        if cfg.dt_s != dt:
            cfg = FaultMonitorConfig(**{**cfg.__dict__, "dt_s": dt})
        self.monitor = FaultMonitor(self.points, cfg)
        self._time_left = np.zeros(1)

    def _reset_source(self) -> None:
        super()._reset_source()
        self.estimated._reset_source()  # the inner wrapper's estimator and counters
        self.monitor.reset()
        inner = self.env.unwrapped
        self._time_left = time_to_phase_end_s(inner.plan.phase, inner.robot.timestep_s)

    def _features(self, info):
        reading_last, _, _ = super()._features(info)
        self.estimated.estimate_substeps(info)
        sub = substeps(self.env)
        sensed = sub["sensed_corner_forces"]
        est = sub["estimated_corner_forces_substeps"]
        t = np.asarray(sub["sensors"]["t_s"], dtype=float)
        idx = np.clip(
            np.rint(t / self.monitor.config.dt_s).astype(int), 0, len(self._time_left) - 1
        )
        flags = self.monitor.update(sensed, est, sub["planned_phase"], t, self._time_left[idx])
        forces = np.array(reading_last, dtype=float)
        if self.substitute:
            bad = flags | ~np.isfinite(forces)
            forces[bad] = est[-1][bad]
        cop = cop_from_corner_forces(forces, self.points)
        contact = forces.reshape(2, -1).sum(axis=1) > MIN_FOOT_FORCE_N
        info["fault_flags"] = flags.copy()
        info["fault_kinds"] = list(self.monitor.kinds)
        info["fault_detected_at_s"] = self.monitor.detected_at_s.copy()
        info["fault_tolerant_corner_forces"] = forces
        info["fault_tolerant_cop"] = cop
        info["fault_monitor_invalid_samples"] = self.monitor.invalid_samples
        return forces, cop, contact
