"""What the estimator knows about the robot: nominal by default, the user's choice
through the wrapper's arguments and `gym.make` kwargs, a known payload at every reset.

Truth: the simulator's contact forces while standing still (total F_z = the true
weight, payload included)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import wrappers
from suralp_env import SuralpWalkEnv, substeps
from wrappers import EstimatedForceObservation, suralp_robot_description

ZERO = np.zeros(12, dtype=np.float32)
EID = wrappers.FEEDBACK_IDS["estimated"]
NOMINAL_KG = 114.0


def _standing_fz_error(env, steps=30, seed=0):
    """Mean (estimated - true) total normal force [N] over the first ``steps`` steps
    (standing in double support before the first step at 0.5 s)."""
    env.reset(seed=seed)
    err = []
    for _ in range(steps):
        env.step(ZERO)
        sub = substeps(env)  # the step's 1 kHz arrays, at any info level
        est = sub["estimated_corner_forces_substeps"].sum(axis=1)
        err.append(est - sub["truth"]["corner_forces"].sum(axis=1))
    return float(np.mean(np.concatenate(err)[100:]))  # after the smoother's zero start


def test_default_is_the_nominal_model_whatever_the_env_draws():
    env = gym.make(EID, estimator_config="full-dynamics", payload_mass_range_kg=(15, 15))
    env.reset(seed=0)
    est = env.get_wrapper_attr("estimator")
    assert env.unwrapped.payload_kg == pytest.approx(15.0)
    assert est.robot.mass == pytest.approx(NOMINAL_KG, abs=0.01)
    # its kinematics model is its own copy: the env's payload does not leak into it
    kin_model = est.robot.kinematics.model
    assert kin_model is not env.unwrapped.model
    assert kin_model.body_subtreemass[1] == pytest.approx(NOMINAL_KG, abs=0.01)
    g = 9.81
    assert _standing_fz_error(env) == pytest.approx(-15.0 * g, rel=0.05)  # 15 kg unknown


def test_known_payload_reaches_the_estimator_at_every_reset():
    env = gym.make(EID, estimator_config="full-dynamics", payload_mass_range_kg=(5, 20),
                   estimator_knows_payload=True)  # fmt: skip
    masses = []
    for seed in range(3):
        err = _standing_fz_error(env, seed=seed)
        est = env.get_wrapper_attr("estimator")
        payload = env.unwrapped.payload_kg
        masses.append(est.robot.mass)
        assert est.robot.mass == pytest.approx(NOMINAL_KG + payload, abs=0.01)
        assert est.dynamics.model.body_subtreemass[1] == pytest.approx(NOMINAL_KG + payload,
                                                                       abs=0.01)  # fmt: skip
        assert abs(err) < 0.01 * (NOMINAL_KG + payload) * 9.81
    assert len(set(np.round(masses, 6))) == 3


def test_mass_friction_and_description_are_the_users_choice():
    env = gym.make(EID, estimator_mass_kg=120.0, estimator_friction=0.6)
    env.reset(seed=0)
    robot = env.get_wrapper_attr("robot")
    assert robot.mass == pytest.approx(120.0) and robot.friction == 0.6
    base = SuralpWalkEnv()
    mine = dataclasses.replace(suralp_robot_description(base), friction=0.3)
    wrapped = EstimatedForceObservation(base, "paper", robot=mine)
    wrapped.reset(seed=0)
    assert wrapped.robot is mine and wrapped.estimator.robot.friction == 0.3
    with pytest.raises(ValueError, match="whole RobotDescription"):
        EstimatedForceObservation(SuralpWalkEnv(), "paper", robot=mine, known_payload=True)
    with pytest.raises(ValueError, match="trunk"):
        suralp_robot_description(SuralpWalkEnv(), mass_kg=10.0)
    with pytest.raises(ValueError, match="friction"):
        suralp_robot_description(SuralpWalkEnv(), friction=0.0)
