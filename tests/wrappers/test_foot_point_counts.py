"""Feet with different numbers of contact points, through the estimated wrapper.

The estimator is told the left foot has six contact points (SURALP's four corners plus
the midpoints of its long edges: the same support polygon) and the right foot four.
Truth: the simulator's contact forces while SURALP stands in double support; each
foot's total normal force and CoP do not depend on how many points describe its sole.
The compiled core (the default) runs them; the Python reference gives the same
estimates through the wrapper's batch path.
"""

import dataclasses

import numpy as np
import pytest

from estimator import ConfigError, EstimatorConfig
from suralp_env import SuralpWalkEnv
from wrappers import EstimatedForceObservation, suralp_robot_description
from wrappers.features import cop_from_corner_forces

ZERO = np.zeros(12, dtype=np.float32)


def _six_point_left(env) -> tuple:
    four = np.asarray(env.unwrapped.robot.contact_points_in_foot, dtype=float)
    xs, ys = np.unique(four[:, 0]), np.unique(four[:, 1])
    mids = np.array([[xs.mean(), ys[0]], [xs.mean(), ys[1]]])
    return four, np.vstack([four, mids])


def test_an_estimator_with_six_points_on_one_foot_runs_through_the_wrapper():
    base = SuralpWalkEnv()
    right, left = _six_point_left(base)
    robot = dataclasses.replace(suralp_robot_description(base), contact_points=(right, left))
    assert robot.corner_counts == (4, 6)
    env = EstimatedForceObservation(base, "effort-aware", robot=robot, include_contact=True)
    obs, _ = env.reset(seed=0)
    n_base = base.observation_space.shape[0]
    assert obs.shape == env.observation_space.shape == (n_base + 10 + 4 + 2,)
    sl = env.observation_structure["corner_forces"]
    assert (sl.start, sl.stop) == (n_base, n_base + 10)
    assert env.estimator.core is not None
    est_fz, true_fz, est_cop, true_cop = [], [], [], []
    for k in range(40):  # standing in double support (the first step starts at 0.5 s)
        obs, *_, info = env.step(ZERO)
        assert np.isfinite(obs).all()
        assert "estimation_error_corner_forces" not in info  # corners differ from the env's
        if k < 10:  # the smoother's zero start
            continue
        f = info["estimated_corner_forces"]
        est_fz.append([f[:4].sum(), f[4:].sum()])
        t = info["true_corner_forces"]  # the last substep's, as the estimate
        true_fz.append([t[:4].sum(), t[4:].sum()])
        est_cop.append(info["estimated_cop"])
        true_cop.append(cop_from_corner_forces(t, right))
    weight = robot.weight_n
    np.testing.assert_allclose(est_fz, true_fz, atol=0.05 * weight)
    np.testing.assert_allclose(est_cop, true_cop, atol=0.01)  # m


def test_the_compiled_core_gives_the_reference_estimates_through_the_wrapper():
    base = SuralpWalkEnv(info_level="substeps")
    right, left = _six_point_left(base)
    robot = dataclasses.replace(suralp_robot_description(base), contact_points=(right, left))
    with pytest.raises(ConfigError, match="corner_counts"):
        _ = robot.n_corners
    envs = [
        EstimatedForceObservation(
            SuralpWalkEnv(info_level="substeps") if core == "python" else base,
            EstimatorConfig.preset("effort-aware", core=core), robot=robot,
        )
        for core in ("compiled", "python")
    ]  # fmt: skip
    assert envs[0].estimator.core is not None and envs[1].estimator.core is None
    for env in envs:
        env.reset(seed=0)
    key = "estimated_corner_forces_substeps"
    for _ in range(60):  # double support, then the first step's lift-off (0.5 s)
        (o1, *_, i1), (o2, *_, i2) = (env.step(ZERO) for env in envs)
        assert i1[key].shape[-1] == 10
        np.testing.assert_allclose(i1[key], i2[key], atol=1e-6, rtol=0)
        assert i1["estimator_reason"] == i2["estimator_reason"]
        np.testing.assert_allclose(o1, o2, atol=1e-4, rtol=0)
