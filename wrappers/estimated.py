"""`EstimatedForceObservation`: the paper's estimator run inside the rollout at 1 kHz."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np

from estimator import ContactForceEstimator, EstimatorConfig, RobotDescription, Sample
from estimator.evaluate import suralp_robot
from wrappers.base import ForceFeatureWrapper
from wrappers.features import cop_from_corner_forces


def suralp_robot_description(env: gym.Env) -> RobotDescription:
    """The estimator's description of a SuralpWalk env's robot (from its MuJoCo model)."""
    return suralp_robot(env.unwrapped)


class EstimatedForceObservation(ForceFeatureWrapper):
    """Appends corner forces and CoP estimated without force sensors.

    The estimator runs on every 1 kHz substep sample of ``info["sensors"]`` (IMU,
    encoders and the motor-current effort reading) with the env's planned contact
    flags as its prior; the last substep's estimate is appended.

    Args:
        env: a ``SuralpWalk-v0`` env (possibly wrapped).
        config: an `EstimatorConfig`, or a preset name: ``"effort-aware"`` (default;
            IMU, encoders and motor currents, contacts estimated), ``"paper"`` (the
            paper's method: IMU and encoders, contacts from the plan),
            ``"full-dynamics"``, ...
        smoothed: append the Kalman-smoothed corner forces (the paper's output)
            rather than QP 2's raw ones.
        include_contact: also append the contact flags the estimator used.

    Info keys added (last substep unless said): ``estimated_corner_forces`` (8,) N,
    ``estimated_cop`` (4,) m, ``estimation_error_corner_forces`` (8,) N (estimate
    minus truth), ``estimator_failures`` (int, substeps of this step with
    ``found=False``: a NaN sample or a failed solve; the previous estimate was held),
    ``estimator_reason`` (str, the last failure's reason, "ok" if none),
    ``estimated_corner_forces_substeps`` (k, 8) N every substep.
    """

    def __init__(
        self,
        env: gym.Env,
        config: EstimatorConfig | str = "effort-aware",
        *,
        smoothed: bool = True,
        include_contact: bool = False,
    ) -> None:
        super().__init__(env, include_contact=include_contact)
        cfg = EstimatorConfig.preset(config) if isinstance(config, str) else config
        self.config = cfg
        self.smoothed = smoothed
        self.estimator = ContactForceEstimator(suralp_robot_description(env), cfg)
        self.dt_s = env.unwrapped.robot.timestep_s
        self.total_failures = 0

    def _reset_source(self) -> None:
        self.estimator.reset()
        self.total_failures = 0

    def _features(self, info):
        return self.estimate_substeps(info)

    def estimate_substeps(self, info: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run the estimator on every substep sample of a step's ``info``.

        Adds the info keys listed in the class docstring and returns the last
        substep's (corner forces (8,) N, CoP (4,) m, contact flags used (2,) bool).
        Other wrappers that need the estimate (fault monitoring) call this.
        """
        s = info["sensors"]
        planned = info["planned_contact"]
        k = len(s["t_s"])
        out = np.empty((k, 2 * self.n_corners))
        failures, reason = 0, "ok"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # failures are counted in info instead
            for i in range(k):
                est = self.estimator.update(
                    Sample(
                        accelerometer=s["accelerometer"][i],
                        gyro=s["gyro"][i],
                        joint_pos=s["joint_pos"][i],
                        joint_vel=s["joint_vel"][i],
                        joint_effort=s["joint_effort"][i],
                        contact=planned[i],
                        dt_s=self.dt_s,
                    )
                )
                out[i] = est.corner_forces_smoothed if self.smoothed else est.corner_forces
                if not est.found:
                    failures += 1
                    reason = est.reason
        self.total_failures += failures
        forces = out[-1]
        cop = cop_from_corner_forces(forces, self.points)
        info["estimated_corner_forces"] = forces
        info["estimated_cop"] = cop
        info["estimated_corner_forces_substeps"] = out
        info["estimation_error_corner_forces"] = forces - info["truth"]["corner_forces"][-1]
        info["estimator_failures"] = failures
        info["estimator_reason"] = reason
        return forces, cop, est.contact
