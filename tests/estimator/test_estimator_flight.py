"""Contact flags against the kinematics, and flight, in every preset.

Truth: the simulator (a biped dropped from 0.2 m carries nothing until it lands) and
statics (a foot 5 cm above the other carries nothing)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from estimator_biped import corner_normal_forces, joint_state, load_model, sensor
from estimator_static import MASS, G, run_static

from estimator import ContactForceEstimator, EstimatorConfig, Sample

PRESETS = ("paper", "full-dynamics", "effort-aware")
H = -0.9


@pytest.mark.parametrize("flags", [[True, True], [False, True]])
def test_a_flagged_foot_high_above_the_other_is_unloaded(flags):
    """The evaluation's case: both feet flagged, the right one 5 cm up."""
    feet = np.array([[0.0, -0.1, H + 0.05], [0.0, 0.1, H]])
    e = run_static(feet, flags, qp1_weight=1e-9, qp2_mode="exact")
    assert e.found and e.contact.tolist() == [False, True]
    assert np.all(e.force_in_world[0] == 0) and np.all(e.corner_forces[:4] == 0)
    assert e.force_in_world[1, 2] == pytest.approx(MASS * G, rel=0.01)
    if flags[0]:
        assert "right foot flagged in contact but 0.050 m above the left" in e.reason
    # 1 cm up is within ContactThresholds.max_height_m (2 cm): still loaded
    feet[0, 2] = H + 0.01
    e = run_static(feet, [True, True], qp2_mode="exact")
    assert e.contact.tolist() == [True, True] and e.force_in_world[0, 2] > 0.1 * MASS * G


def _drop(height_m: float = 0.2, steps: int = 700):
    """The biped released ``height_m`` above its standing pose; per sample its reading
    and true corner forces."""
    model = load_model()
    data = mujoco.MjData(model)
    data.qpos[2] += height_m
    out = []
    for _ in range(steps):
        q, qd = joint_state(model, data)  # the state the step starts from, as the env records
        mujoco.mj_step(model, data)
        out.append((
            Sample(accelerometer=sensor(model, data, "accelerometer"),
                   gyro=sensor(model, data, "gyro"), joint_pos=q, joint_vel=qd,
                   joint_effort=np.array(data.actuator_force), contact=[True, True],
                   dt_s=model.opt.timestep),
            corner_normal_forces(model, data),
        ))  # fmt: skip
    return out


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("source", ["plan", "estimated"])
def test_flight_is_detected_while_the_plan_says_both_feet_down(biped_robot, preset, source):
    """Dropped: the plan flags both feet all along. In the air every preset (and the
    contact estimator) gives zero wrenches and reason "flight"; once landed, load."""
    run = _drop()
    est = ContactForceEstimator(biped_robot, EstimatorConfig.preset(preset, contact_source=source))
    airborne = landed = 0
    for k, (s, true) in enumerate(run):
        e = est.update(s)
        assert e.found and np.isfinite(e.corner_forces_smoothed).all()
        if true.sum() == 0 and k >= 5 and run[k - 5][1].sum() == 0 and k < 150:
            airborne += 1  # in the air for >= 5 ms (before the first touchdown)
            assert e.reason == "flight", (k, e.reason)
            assert np.all(e.force_in_world == 0) and np.all(e.corner_forces == 0)
        if k > 600:  # settled on the floor
            landed += 1
            assert e.contact.tolist() != [False, False]
            assert e.force_in_world[:, 2].sum() == pytest.approx(true.sum(), rel=0.05)
    assert airborne > 100 and landed > 50


@pytest.mark.parametrize("preset", PRESETS)
def test_an_all_zero_sample_is_flight(biped_robot, preset):
    """The evaluation's case: accelerometer, gyro, joints and efforts all 0 (free fall)."""
    est = ContactForceEstimator(biped_robot, EstimatorConfig.preset(preset))
    z = np.zeros(12)
    for _ in range(5):
        e = est.update(
            Sample(
                accelerometer=np.zeros(3),
                gyro=np.zeros(3),
                joint_pos=z,
                joint_vel=z,
                joint_effort=z,
                contact=[True, True],
                dt_s=1e-3,
            )
        )
    assert e.found and e.reason == "flight"
    assert np.all(e.force_in_world == 0) and np.all(e.corner_forces_smoothed == 0)
