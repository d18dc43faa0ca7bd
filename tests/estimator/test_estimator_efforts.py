"""Effort-aware estimation and contact-state estimation on the SURALP walk (issue 6).

Bounds from `python -m estimator.tools.walk_accuracy` (docs/results/estimator_accuracy.md):
effort-aware 1.08% of mg with the true torques, 1.18% with the realistic reading;
contacts agree with the truth on 99.1% of samples, touchdowns found within 1 ms.
"""

import numpy as np
import pytest

from estimator import ContactForceEstimator, EstimatorConfig, MissingInputError, Sample
from estimator.tools.contact_accuracy import touchdown_delays_ms
from estimator.tools.walk_accuracy import accuracy, run_variant
from wrappers.suralp import suralp_robot

pytestmark = pytest.mark.slow
MG = 114.0 * 9.81


@pytest.fixture(scope="module")
def robot(paper_walk):
    return suralp_robot(paper_walk.env)


@pytest.fixture(scope="module")
def effort_runs(paper_walk, robot):
    cfg = EstimatorConfig.preset("effort-aware")
    return {
        "true": run_variant(robot, cfg, paper_walk, efforts=paper_walk.truth["joint_effort"]),
        "reading": run_variant(robot, cfg, paper_walk),
    }


def test_effort_aware_meets_the_issue_targets(effort_runs, paper_walk):
    exact = accuracy(effort_runs["true"], paper_walk, MG)
    real = accuracy(effort_runs["reading"], paper_walk, MG)
    assert exact["corner_rmse_pct_mg_all"] <= 1.5
    assert 100 * exact["corner_rmse_n_ds"] / MG <= 2.0
    assert real["corner_rmse_pct_mg_all"] <= 2.5
    assert exact["share_not_found"] == 0 and real["share_negative_force"] == 0


def test_efforts_resolve_the_double_support_split(effort_runs, paper_walk, robot):
    """Per-foot F_z in double support: the effort rows see what the IMU cannot."""
    full = run_variant(robot, EstimatorConfig.preset("full-dynamics"), paper_walk)
    ds = paper_walk.planned_phase == 0
    true_fz = paper_walk.truth["corner_forces"][:, :4].sum(axis=1)

    def rms(out):
        return np.sqrt(np.mean((out["corner_raw"][ds, :4].sum(axis=1) - true_fz[ds]) ** 2))

    assert rms(effort_runs["reading"]) < 0.25 * rms(full)


def test_contact_estimation_against_true_contacts(effort_runs, paper_walk):
    used = effort_runs["reading"]["contact_used"]
    true = paper_walk.true_contact
    agreement = np.mean(np.all(used == true, axis=1))
    plan = np.mean(np.all(paper_walk.planned_contact == true, axis=1))
    assert agreement >= 0.99 and agreement > plan
    delays = touchdown_delays_ms(true, used, 0.001)
    assert not np.isnan(delays).any()
    assert np.median(np.abs(delays)) <= 5.0


def test_estimated_contacts_beat_the_plan(effort_runs, paper_walk, robot):
    planned = run_variant(
        robot, EstimatorConfig.preset("effort-aware", contact_source="plan"), paper_walk
    )
    a_est = accuracy(effort_runs["reading"], paper_walk, MG)
    a_plan = accuracy(planned, paper_walk, MG)
    assert a_est["corner_rmse_n_all"] < 0.7 * a_plan["corner_rmse_n_all"]


def test_leg_implied_loads_standing(paper_walk, robot):
    """At rest in double support each leg's efforts imply its foot's true load."""
    est = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    s, k = paper_walk.sensors, 300  # t = 0.3 s: still standing
    for i in range(k + 1):
        sample = Sample(accelerometer=s["accelerometer"][i], gyro=s["gyro"][i],
                        joint_pos=s["joint_pos"][i], joint_vel=s["joint_vel"][i],
                        joint_effort=paper_walk.truth["joint_effort"][i],
                        contact=paper_walk.planned_contact[i], dt_s=0.001)  # fmt: skip
        e = est.update(sample)
    legs = est.effort_rows.leg_wrenches()[:, 2]
    true = paper_walk.truth["corner_forces"][k].reshape(2, 4).sum(axis=1)
    np.testing.assert_allclose(legs, true, atol=15.0)
    np.testing.assert_allclose(e.force_in_foot[:, 2], true, atol=15.0)


def test_defined_results_for_impossible_contact_input(paper_walk, robot):
    s = paper_walk.sensors
    est = ContactForceEstimator(robot, EstimatorConfig.preset("full-dynamics"))
    base = dict(
        accelerometer=s["accelerometer"][2000],
        gyro=s["gyro"][2000],
        joint_pos=s["joint_pos"][2000],
        joint_vel=s["joint_vel"][2000],
        dt_s=0.001,
    )
    # a flight phase: no foot in contact -> zero wrench, a reason, no NaN
    e = est.update(Sample(contact=[False, False], **base))
    assert e.found and e.reason == "flight"
    assert np.all(e.corner_forces == 0) and np.isfinite(e.force_in_world).all()
    # efforts required but missing: the caller's mistake, raised with the field named,
    # and no filter moved (the next complete sample is as if it had never come)
    eff = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    ref = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    with pytest.raises(MissingInputError, match="joint_effort"):
        eff.update(Sample(contact=[True, True], **base))
    full = Sample(contact=[True, True], joint_effort=s["joint_effort"][2000], **base)
    assert eff.update(full).corner_forces.tolist() == ref.update(full).corner_forces.tolist()


def test_estimated_contacts_ignore_a_foot_flagged_in_the_air(paper_walk, robot):
    """The plan flags both feet at mid swing: the estimated source unloads the swinging one."""
    est = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    s = paper_walk.sensors
    t_mid = 850  # t = 0.85 s: left single support, the right foot near its apex
    assert paper_walk.truth["foot_pos"][t_mid, 0, 2] > 0.03
    for i in range(t_mid + 1):
        e = est.update(Sample(accelerometer=s["accelerometer"][i], gyro=s["gyro"][i],
                              joint_pos=s["joint_pos"][i], joint_vel=s["joint_vel"][i],
                              joint_effort=s["joint_effort"][i], contact=[True, True],
                              dt_s=0.001))  # fmt: skip
    assert e.contact.tolist() == [False, True]
    assert np.all(e.corner_forces[:4] == 0)
