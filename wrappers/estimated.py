"""`EstimatedForceObservation`: the paper's estimator run inside the rollout at 1 kHz."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np

from estimator import ContactForceEstimator, EstimatorConfig, RobotDescription, Sample
from suralp_env.stepinfo import publish_substeps, substeps
from wrappers.base import ForceFeatureWrapper
from wrappers.suralp import suralp_robot_description


class EstimatedForceObservation(ForceFeatureWrapper):
    """Appends corner forces and CoP estimated without force sensors.

    The estimator runs on every 1 kHz substep sample of the step (`substeps`: IMU,
    encoders and the motor-current effort reading) with the env's planned contact
    flags as its prior; the last substep's estimate is appended.

    What the estimator knows about the robot is the user's choice; by default the
    nominal model (114 kg, ``RobotParams.friction``), as a real robot's estimator has,
    whatever mass or friction the env draws per episode.

    Args:
        env: a ``SuralpWalk-v0`` env (possibly wrapped).
        config: an `EstimatorConfig`, or a preset name: ``"effort-aware"`` (default;
            IMU, encoders and motor currents, contacts estimated), ``"paper"`` (the
            paper's method: IMU and encoders, contacts from the plan),
            ``"full-dynamics"``, ...
        smoothed: append the Kalman-smoothed corner forces (the paper's output)
            rather than QP 2's raw ones.
        include_contact: also append the contact flags the estimator used.
        robot: a whole `RobotDescription` for the estimator (then ``mass_kg``,
            ``friction`` and ``known_payload`` must be left unset).
        mass_kg: total mass the estimator assumes [kg] (see `suralp_robot_description`).
        friction: friction coefficient the estimator assumes.
        known_payload: at every reset, give the estimator the payload the env drew
            (``payload_mass_range_kg``): its mass, CoM and inverse-dynamics model are
            rebuilt with it. Default False: the payload is unknown to the estimator.

    Info keys added (last substep unless said): ``estimated_corner_forces`` (k,) N (the
    description's corners, right foot first: 8 on SURALP), ``estimated_cop`` (4,) m,
    ``estimation_error_corner_forces`` (k,) N (estimate
    minus truth; only when the estimator's contact points are the env's),
    ``estimator_failures`` (int, substeps of this step with
    ``found=False``: a NaN sample or a failed solve; the previous estimate was held),
    ``estimator_reason`` (str, the last failure's reason, "ok" if none). Per substep
    (`suralp_env.stepinfo.substeps`, and ``info`` at ``info_level="substeps"``):
    ``estimated_corner_forces_substeps`` (substeps, k) N.
    """

    def __init__(
        self,
        env: gym.Env,
        config: EstimatorConfig | str = "effort-aware",
        *,
        smoothed: bool = True,
        include_contact: bool = False,
        robot: RobotDescription | None = None,
        mass_kg: float | None = None,
        friction: float | None = None,
        known_payload: bool = False,
    ) -> None:
        if robot is not None and (mass_kg is not None or friction is not None or known_payload):
            raise ValueError(
                "robot= is a whole RobotDescription: leave mass_kg, friction and "
                "known_payload unset (change the description instead)"
            )
        cfg = EstimatorConfig.preset(config) if isinstance(config, str) else config
        self.config = cfg
        self.smoothed = smoothed
        self.known_payload = bool(known_payload)
        self._mass_kg, self._friction = mass_kg, friction
        self._payload_kg = 0.0  # the payload the estimator's model holds
        if robot is None:
            robot = suralp_robot_description(env, mass_kg=mass_kg, friction=friction)
        # the feature layout is the estimator's: its description's contact points
        super().__init__(env, include_contact=include_contact, points=robot.foot_points)
        env_pts = np.asarray(env.unwrapped.robot.contact_points_in_foot, dtype=float)
        self._same_corners = all(np.array_equal(p, env_pts) for p in robot.foot_points)
        self.estimator = ContactForceEstimator(robot, cfg)
        self.dt_s = env.unwrapped.robot.timestep_s
        self.total_failures = 0

    @property
    def robot(self) -> RobotDescription:
        """The description the estimator uses now."""
        return self.estimator.robot

    def _reset_source(self) -> None:
        payload = self.env.unwrapped.payload_kg
        if self.known_payload and payload != self._payload_kg:
            robot = suralp_robot_description(
                self.env, mass_kg=self._mass_kg, friction=self._friction, payload_kg=payload
            )
            self.estimator = ContactForceEstimator(robot, self.config)
            self._payload_kg = payload
        self.estimator.reset()
        self.total_failures = 0

    def _features(self, info):
        return self.estimate_substeps(info)

    def estimate_substeps(self, info: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run the estimator on every substep sample of the step just taken.

        Adds the info keys listed in the class docstring and returns the last
        substep's (corner forces (k,) N, CoP (4,) m, contact flags used (2,) bool).
        Other wrappers that need the estimate (fault monitoring) call this.
        """
        sub = substeps(self.env)
        s, planned = sub["sensors"], sub["planned_contact"]
        est = self.estimator
        if est.core is not None:  # the compiled core: every substep in one call
            b = est.update_arrays(
                s["accelerometer"], s["gyro"], s["joint_pos"], planned, self.dt_s,
                joint_vel=s["joint_vel"], joint_effort=s["joint_effort"],
                warn=False,  # failures are counted in info instead
            )  # fmt: skip
            out = b.corner_forces_smoothed if self.smoothed else b.corner_forces
            failures = b.failures
            reason = b.reason(int(np.flatnonzero(~b.found)[-1])) if failures else "ok"
            last_contact = b.contact_of(-1)
            forces = b.corners_of(-1, self.smoothed)
        else:
            out, failures, reason, last_contact = self._estimate_each(s, planned)
            forces = out[-1].copy()
        self.total_failures += failures
        cop = self._cop(forces)
        info["estimated_corner_forces"] = forces
        info["estimated_cop"] = cop
        publish_substeps(self.env, info, estimated_corner_forces_substeps=out)
        if self._same_corners:  # (an estimator whose feet differ from the env's: no error)
            info["estimation_error_corner_forces"] = forces - sub["truth"]["corner_forces"][-1]
        info["estimator_failures"] = failures
        info["estimator_reason"] = reason
        return forces, cop, last_contact

    def _estimate_each(self, s: dict, planned: np.ndarray):
        """The Python path (configs the compiled core does not run): one `Sample` per
        substep; returns (corner forces (k, 8), failures, last reason, last contact)."""
        k = len(s["t_s"])
        out = np.empty((k, self.n_total))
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
        return out, failures, reason, est.contact
