"""Bad input: shape errors name expected and actual shapes; NaN/inf samples are held
without touching any filter state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from estimator_biped import CORNERS, load_model, simulate

from estimator import (
    ConfigError,
    ContactForceEstimator,
    EstimatorConfig,
    RobotDescription,
    Sample,
    ShapeError,
)


def _sample(**kw):
    base = dict(accelerometer=np.array([0, 0, 9.81]), gyro=np.zeros(3), joint_pos=np.zeros(12),
                contact=np.array([True, True]), dt_s=1e-3)  # fmt: skip
    base.update(kw)
    return Sample(**base)


@pytest.mark.parametrize(
    ("field", "value", "expected", "actual"),
    [
        ("accelerometer", np.zeros(4), "(3,)", "(4,)"),
        ("gyro", np.zeros((3, 1)), "(3,)", "(3, 1)"),
        ("contact", np.array([True, False, True]), "(2,)", "(3,)"),
        ("joint_vel", np.zeros(11), "(12,)", "(11,)"),
        ("orientation", np.zeros(3), "(4,)", "(3,)"),
    ],
)
def test_sample_shape_errors_name_expected_and_actual(field, value, expected, actual):
    with pytest.raises(ShapeError) as info:
        _sample(**{field: value})
    msg = str(info.value)
    assert field in msg and expected in msg and actual in msg
    assert isinstance(info.value, ValueError)


def test_update_rejects_a_joint_count_mismatch(biped_robot):
    est = ContactForceEstimator(biped_robot)
    with pytest.raises(ShapeError, match=r"joint_pos: expected shape \(12,\), got \(11,\)"):
        est.update(_sample(joint_pos=np.zeros(11)))


def test_config_and_description_errors(biped_model):
    with pytest.raises(ConfigError, match="qp2_mode"):
        EstimatorConfig.preset("paper", qp2_mode="nope")
    with pytest.raises(ConfigError, match="unknown preset"):
        EstimatorConfig.preset("fast")
    with pytest.raises(ConfigError, match="no site named 'nope'"):
        RobotDescription.from_mujoco(
            biped_model, root_joint="root", joint_names=["right_knee"], imu_site="nope",
            foot_sites=("right_sole", "left_sole"), contact_points_in_foot=CORNERS,
            friction=0.8,
        )  # fmt: skip
    with pytest.raises(ConfigError, match="span no area"):
        RobotDescription.from_mujoco(
            biped_model, root_joint="root", joint_names=["right_knee"], imu_site="imu",
            foot_sites=("right_sole", "left_sole"), contact_points_in_foot=CORNERS[:2],
            friction=0.8,
        )  # fmt: skip
    with pytest.raises(ValueError, match="dt_s"):
        _sample(dt_s=0.0)


def _samples_from_sim():
    model = load_model(trunk_com_x=0.02)
    rec = simulate(model, 60, settle=300)
    out = []
    for k, r in enumerate(rec):
        contact = [True, True] if k < 30 else [True, False]
        out.append(Sample(accelerometer=r["accelerometer"], gyro=r["gyro"],
                          joint_pos=r["joint_pos"], joint_vel=r["joint_vel"], contact=contact,
                          dt_s=1e-3))  # fmt: skip
    return out


@pytest.mark.parametrize("preset", ["paper", "full-dynamics"])
@pytest.mark.parametrize("bad_field", ["accelerometer", "gyro", "joint_pos", "joint_vel"])
def test_nan_sample_is_held_and_leaves_state_untouched(biped_robot, preset, bad_field):
    samples = _samples_from_sim()
    ref = ContactForceEstimator(biped_robot, EstimatorConfig.preset(preset))
    expected = [ref.update(s) for s in samples]
    est = ContactForceEstimator(biped_robot, EstimatorConfig.preset(preset))
    got = []
    for k, s in enumerate(samples):
        if k in (20, 40):
            bad_value = getattr(s, bad_field).copy()
            bad_value[1] = np.nan if k == 20 else np.inf
            held = est.update(dataclasses.replace(s, **{bad_field: bad_value}))
            assert not held.found and bad_field in held.reason
            np.testing.assert_array_equal(held.corner_forces, got[-1].corner_forces)
            np.testing.assert_array_equal(held.cop_in_foot, got[-1].cop_in_foot)
        got.append(est.update(s))
    for a, b in zip(expected, got, strict=True):
        assert a.found and b.found
        np.testing.assert_array_equal(a.corner_forces_smoothed, b.corner_forces_smoothed)
        np.testing.assert_array_equal(a.corner_forces, b.corner_forces)
        np.testing.assert_array_equal(a.force_in_world, b.force_in_world)


def test_known_orientation_missing_is_reported(biped_robot):
    est = ContactForceEstimator(
        biped_robot, EstimatorConfig.preset("paper", orientation_source="known")
    )
    e = est.update(_sample())
    assert not e.found and "orientation" in e.reason
    assert np.all(e.corner_forces == 0)
