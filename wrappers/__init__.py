"""Observation wrappers: estimated or sensed foot forces appended to SuralpWalk-v0.

Importing this package registers the three feedback conditions:

| id | observation |
|---|---|
| ``SuralpWalk-v0`` | raw IMU + encoders (registered by ``suralp_env``) |
| ``SuralpWalkEstimatedForces-v0`` | + corner forces and CoP from the estimator |
| ``SuralpWalkSensedForces-v0`` | + the same from simulated corner force sensors |

The two force conditions have identical layouts and bounds. Keyword arguments
of `gymnasium.make` go to the env, except ``estimator_config``,
``estimator_robot``, ``estimator_mass_kg``, ``estimator_friction`` and
``estimator_knows_payload`` (estimated: what the estimator runs and knows, see
`EstimatedForceObservation`), ``sensor_model`` (sensed), and ``include_contact``
(both).
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import register

import suralp_env
from wrappers.accuracy import ACCURACY_KEYS, EstimationAccuracy
from wrappers.estimated import EstimatedForceObservation
from wrappers.fault_tolerant import FaultTolerantForceObservation
from wrappers.faults import FaultMonitor, FaultMonitorConfig
from wrappers.features import cop_from_corner_forces
from wrappers.sensed import ForceSensorModel, SensorFault, SensorForceObservation
from wrappers.suralp import suralp_robot, suralp_robot_description

FEEDBACK_IDS = {
    "none": "SuralpWalk-v0",
    "estimated": "SuralpWalkEstimatedForces-v0",
    "sensed": "SuralpWalkSensedForces-v0",
}
"""Env id of each feedback condition."""


def make_estimated(
    estimator_config="effort-aware",
    include_contact: bool = False,
    smoothed=True,
    track_accuracy: bool = True,
    estimator_robot=None,
    estimator_mass_kg: float | None = None,
    estimator_friction: float | None = None,
    estimator_knows_payload: bool = False,
    **env_kwargs,
) -> gym.Env:
    """SuralpWalk-v0 with `EstimatedForceObservation` (entry point of its id), and
    `EstimationAccuracy` on top unless ``track_accuracy=False``.

    The default estimator is ``"effort-aware"``: the best one that needs no force
    sensor (IMU, encoders and motor currents, contacts estimated); ``"paper"`` is
    the paper's method (IMU and encoders alone, contacts from the gait plan).
    ``estimator_robot``, ``estimator_mass_kg``, ``estimator_friction`` and
    ``estimator_knows_payload`` are the wrapper's ``robot``, ``mass_kg``,
    ``friction`` and ``known_payload`` (what the estimator knows; default the
    nominal model)."""
    env = suralp_env.SuralpWalkEnv(**env_kwargs)
    env = EstimatedForceObservation(
        env, estimator_config, include_contact=include_contact, smoothed=smoothed,
        robot=estimator_robot, mass_kg=estimator_mass_kg, friction=estimator_friction,
        known_payload=estimator_knows_payload,
    )  # fmt: skip
    return EstimationAccuracy(env) if track_accuracy else env


def make_sensed(
    sensor_model: ForceSensorModel | None = None, include_contact: bool = False, **env_kwargs
) -> gym.Env:
    """SuralpWalk-v0 with `SensorForceObservation` (entry point of its id)."""
    env = suralp_env.SuralpWalkEnv(**env_kwargs)
    return SensorForceObservation(env, sensor_model, include_contact=include_contact)


for _id, _entry in (
    (FEEDBACK_IDS["estimated"], "wrappers:make_estimated"),
    (FEEDBACK_IDS["sensed"], "wrappers:make_sensed"),
):
    if _id not in gym.registry:
        register(id=_id, entry_point=_entry, max_episode_steps=suralp_env.PAPER_WALK_STEPS)

__all__ = [
    "ACCURACY_KEYS",
    "FEEDBACK_IDS",
    "EstimationAccuracy",
    "FaultMonitor",
    "FaultMonitorConfig",
    "FaultTolerantForceObservation",
    "EstimatedForceObservation",
    "ForceSensorModel",
    "SensorFault",
    "SensorForceObservation",
    "cop_from_corner_forces",
    "make_estimated",
    "make_sensed",
    "suralp_robot",
    "suralp_robot_description",
]
