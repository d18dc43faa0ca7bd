"""The compiled core against the Python reference on issue 13's rules, through both
entry points (`update` per `Sample`, `update_arrays` on batches): every bad input the
reference handles (NaN/inf and values beyond `InputLimits` in every field, dt out of
range), flight (a dropped biped, all-zero samples), contact flags against the
kinematics (a swinging foot flagged down), and the fallback of ``core="auto"``. The
reference is tested against the simulator elsewhere (test_estimator_flight.py, ...);
here the truth is the reference."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from compiled_pairs import (
    PRESETS,
    assert_same,
    pair,
    run_batches,
    run_both,
    run_rule_thresholds,
    stack,
    walk_samples,
)
from estimator_biped import joint_state, load_model, sensor

from estimator import (
    ConfigError,
    ContactForceEstimator,
    EstimatorConfig,
    MissingInputError,
    Sample,
    ShapeError,
)
from estimator.sample import _ARRAY_FIELDS, InputLimits
from wrappers.suralp import suralp_robot

LIM = InputLimits()
UNIT_Q = np.array([1.0, 0.0, 0.0, 0.0])


def _spoil(s: Sample, k: int) -> tuple[Sample, str]:
    """Sample ``s`` spoiled in the ``k``-th way (cycling), and the field it names."""
    kinds = [(f, how) for f in _ARRAY_FIELDS for how in ("nan", "inf", "-inf", "big", "sum")]
    kinds += [("dt_s", v) for v in (np.nan, np.inf, 1e-7, 2.0)]
    name, how = kinds[k % len(kinds)]
    if name == "dt_s":
        return dataclasses.replace(s, dt_s=how), name
    v = getattr(s, name).copy()
    if how in ("nan", "inf", "-inf"):
        v[k % v.size] = float(how)
    elif name == "orientation":
        v *= 1.5 if how == "big" else 0.5
    elif how == "big":
        v[k % v.size] = -2.0 * getattr(LIM, name)
    else:  # finite, but a sum of the values overflows
        v[:] = 1e308
    return dataclasses.replace(s, **{name: v}), name


def _spoiled_walk(rec, n: int, every: int) -> tuple[list[Sample], list[str]]:
    samples = [dataclasses.replace(s, orientation=UNIT_Q) for s in walk_samples(rec)[:n]]
    names = []
    for j, i in enumerate(range(7, n, every)):
        samples[i], name = _spoil(samples[i], j)
        names.append(name)
    return samples, names


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_every_bad_input_is_held_as_the_reference_holds_it(paper_walk, preset):
    samples, names = _spoiled_walk(paper_walk, 700, 20)
    for run in (run_both, run_batches):
        reasons = run(suralp_robot(paper_walk.env), preset, samples)
        held = [r for r in reasons if "in sample" in r]
        assert len(held) == len(names)
        for r, name in zip(held, names, strict=True):
            assert name in r


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_bad_inputs_on_a_noisy_pushed_walk_with_estimated_contacts(noisy_push_walk, preset):
    samples, _ = _spoiled_walk(noisy_push_walk, 1200, 50)
    robot = suralp_robot(noisy_push_walk.env)
    run_both(robot, preset, samples, contact_source="estimated")
    run_batches(robot, preset, samples, contact_source="estimated")


@pytest.mark.slow
def test_both_lift_off_rules_on_a_noisy_pushed_walk(noisy_push_walk):
    """The windowed lift-off test with the touchdown height gate (the default) and the
    run-length test without the gate: the core takes the reference's decisions."""
    samples = walk_samples(noisy_push_walk)
    robot = suralp_robot(noisy_push_walk.env)
    ref, _ = pair(robot, "effort-aware")
    assert ref.contact_estimator.th.off_leg_rule == "mean"
    run_both(robot, "effort-aware", samples)
    run_batches(robot, "effort-aware", samples)
    run_both(robot, "effort-aware", samples, contact_thresholds=run_rule_thresholds(robot))


def test_missing_fields_hold_in_both_entry_points(paper_walk):
    robot = suralp_robot(paper_walk.env)
    samples = walk_samples(paper_walk, efforts=False)[:30]
    with pytest.raises(MissingInputError, match="needs joint_effort"):
        run_batches(robot, "effort-aware", samples)
    reasons = run_batches(robot, "paper", samples, orientation_source="known")
    assert set(reasons) == {"no orientation in sample (orientation_source='known')"}


def test_the_batch_refuses_what_a_sample_refuses(paper_walk):
    """dt <= 0 (a ValueError from `Sample`) and wrong shapes (`ShapeError`)."""
    _, com = pair(suralp_robot(paper_walk.env), "paper")
    kw = stack(walk_samples(paper_walk)[:3])
    kw["dt_s"] = np.array([1e-3, 0.0, 1e-3])
    with pytest.raises(ValueError, match="dt_s must be > 0"):
        com.update_arrays(**kw)
    kw["dt_s"] = 1e-3
    kw["joint_vel"] = kw["joint_vel"][:, :5]
    with pytest.raises(ValueError, match="joint_vel: expected shape"):
        com.update_arrays(**kw)


def _drop(height_m: float = 0.2, steps: int = 400, roll_rad: float = 0.03) -> list[Sample]:
    """The test biped released ``height_m`` above its standing pose, rolled by
    ``roll_rad``, flagged down. (Level, the symmetric biped lands on both feet at
    once: its legs' implied loads tie to 1e-12 of their 1e6 N size at touchdown, and
    which foot the contact estimator keeps is decided by rounding, in either path.)"""
    model = load_model()
    data = mujoco.MjData(model)
    data.qpos[2] += height_m
    data.qpos[3:7] = [np.cos(roll_rad / 2), np.sin(roll_rad / 2), 0.0, 0.0]
    out = []
    for _ in range(steps):
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        q, qd = joint_state(model, data)
        out.append(Sample(accelerometer=sensor(model, data, "accelerometer"),
                          gyro=sensor(model, data, "gyro"), joint_pos=q, joint_vel=qd,
                          joint_effort=np.array(data.actuator_force), contact=[True, True],
                          dt_s=model.opt.timestep))  # fmt: skip
    return out


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("source", ["plan", "estimated"])
def test_flight_matches_the_reference(biped_robot, preset, source):
    """Dropped from 0.2 m (the plan flags both feet all along), and all-zero samples
    (the free fall of the evaluation) from a fresh start."""
    zero = Sample(accelerometer=np.zeros(3), gyro=np.zeros(3), joint_pos=np.zeros(12),
                  joint_vel=np.zeros(12), joint_effort=np.zeros(12), contact=[True, True],
                  dt_s=1e-3)  # fmt: skip
    for run in (run_both, run_batches):
        reasons = run(biped_robot, preset, _drop(), contact_source=source)
        assert reasons.count("flight") > 100 and reasons[-1] != "flight"  # then it landed
        reasons = run(biped_robot, preset, [zero] * 20, contact_source=source)
        assert reasons[-1] == "flight"


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_flags_against_the_kinematics_match_the_reference(noisy_push_walk, preset):
    """Both feet flagged all along: the swinging foot is unflagged when high."""
    n = len(noisy_push_walk.t_s)
    both = np.ones((n, 2), dtype=bool)
    samples = walk_samples(noisy_push_walk, contact=both)[:n]
    robot = suralp_robot(noisy_push_walk.env)
    for run in (run_both, run_batches):
        reasons = run(robot, preset, samples, contact_source="plan")
        assert sum("m above the" in r for r in reasons) > 100


def test_auto_falls_back_with_a_reason_and_compiled_refuses(biped_robot):
    for over, why in ((dict(solver="osqp"), "osqp"), (dict(method="pinv"), "pinv")):
        est = ContactForceEstimator(biped_robot, EstimatorConfig.preset("paper", **over))
        assert est.core is None and why in est.core_unsupported
        with pytest.raises(ConfigError, match=f"core='compiled' cannot run.*{why}"):
            ContactForceEstimator(biped_robot, EstimatorConfig.preset("paper", core="compiled",
                                                                      **over))  # fmt: skip
    est = ContactForceEstimator(biped_robot, EstimatorConfig.preset("paper"))
    assert est.core is not None and est.core_unsupported is None


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning")  # the reference's numpy
@pytest.mark.parametrize("preset", PRESETS)
def test_extreme_values_within_widened_limits_fail_and_hold_alike(biped_robot, preset):
    """`InputLimits` opened to 1e308: huge readings reach the QPs, which fail (warned,
    previous estimate held) in both paths alike, and the next sane sample recovers."""
    wide = InputLimits(accelerometer=1e308, gyro=1e308, joint_pos=1e308, joint_vel=1e308,
                       joint_effort=1e308)  # fmt: skip
    z = np.zeros(12)
    samples = [
        Sample(accelerometer=acc, gyro=np.zeros(3), joint_pos=z, joint_vel=z,
               joint_effort=np.full(12, eff), contact=[True, True], dt_s=1e-3)
        for acc in ([0, 0, 9.81], [0, 0, 1e306], [1e200, 0, 9.81], [0, 0, 9.81])
        for eff in (0.0, 1e300)
    ] + [Sample(accelerometer=[0, 0, 9.81], gyro=np.zeros(3), joint_pos=z, joint_vel=z,
                joint_effort=z, contact=[True, True], dt_s=1e-3)] * 5  # fmt: skip
    for run in (run_both, run_batches):
        reasons = run(biped_robot, preset, samples, input_limits=wide)
        assert sum(r.startswith("QP 1 failed") for r in reasons) >= 3 and reasons[-1] == "ok"


def test_inverse_dynamics_shortcut_only_where_it_equals_mj_inverse():
    """The core's ``mj_rne`` + armature stands in for ``mj_inverse`` only on a model
    where the two agree; with joint damping (a passive force) it runs ``mj_inverse``,
    and both models give the reference's estimates."""
    from estimator_biped import CORNERS, JOINTS

    from estimator import RobotDescription
    from estimator.native import rne_matches_inverse

    for damping, shortcut in ((0.0, True), (2.0, False)):
        model = load_model()
        model.dof_damping[6:] = damping
        robot = RobotDescription.from_mujoco(
            model, root_joint="root", joint_names=JOINTS, imu_site="imu",
            foot_sites=("right_sole", "left_sole"), contact_points_in_foot=CORNERS,
            friction=0.8,
        )  # fmt: skip
        ref, com = pair(robot, "effort-aware")
        assert rne_matches_inverse(ref.dynamics.model) is shortcut
        assert com.core._rne_ok is shortcut
        run_both(robot, "effort-aware", _drop(steps=150))


@pytest.mark.slow
def test_qp1_without_daqp_agrees_with_daqp_to_1e9_newton(paper_walk):
    """Where no row of QP 1 binds the core takes the unconstrained minimiser instead
    of calling DAQP (`core_qp.qp1_unconstrained`): on those samples of the walk the
    foot wrenches equal the reference's (DAQP on every sample) to 1e-9 N, and the
    shortcut served most samples."""
    robot = suralp_robot(paper_walk.env)
    ref, com = pair(robot, "paper")
    served = 0
    for s in walk_samples(paper_walk)[:3000]:
        a, b = ref.update(s), com.update(s)
        if (
            a.found
            and a.contact.any()
            and not any(".corner" not in n for n in a.active_constraints)
        ):
            served += 1
            np.testing.assert_allclose(a.force_in_foot, b.force_in_foot, rtol=0, atol=1e-9)
            np.testing.assert_allclose(a.moment_in_foot, b.moment_in_foot, rtol=0, atol=1e-9)
    assert served > 2000


def test_a_table_out_of_step_with_its_layout_raises(biped_robot):
    """The compiled core reads its parameter table at fixed row indices
    (`core_layout.unpack`): a row of another kind, or a table of another length, raises
    before anything is read through it, and the right table runs again."""
    from estimator.core_layout import K_F1, K_INT

    est = ContactForceEstimator(biped_robot, EstimatorConfig.preset("paper"))
    z = np.zeros(12)
    s = Sample(accelerometer=[0, 0, 9.81], gyro=np.zeros(3), joint_pos=z, contact=[True, True],
               dt_s=1e-3)  # fmt: skip
    first = est.update(s).corner_forces.copy()
    core = est.core
    good = core._table
    bad = good.copy()
    bad[int(np.flatnonzero(good[:, 1] == K_INT)[-1]), 1] = K_F1
    for table in (bad, good[:-1].copy()):
        core._table = table
        with pytest.raises(ValueError, match="parameter table out of step with its layout"):
            est.update(s)
    core._table = good
    est.reset()
    assert np.array_equal(est.update(s).corner_forces, first)


def test_a_sample_without_efforts_raises_and_moves_nothing(paper_walk):
    """``effort-aware``, `update` of a `Sample` without ``joint_effort``: MissingInputError
    on both paths, for a sample holding NaN too (the effort check comes first, as in the
    reference), and the compiled core's state is untouched: its walk goes on bit for bit
    as that of an estimator that never saw the bad samples."""
    robot = suralp_robot(paper_walk.env)
    samples = walk_samples(paper_walk)[:60]
    bare = walk_samples(paper_walk, efforts=False)[30]
    bad = (bare, dataclasses.replace(bare, gyro=np.array([np.nan, 0.0, 0.0])))
    ref, com = pair(robot, "effort-aware")
    clean = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware", core="compiled"))
    for i, s in enumerate(samples):
        if i == 30:
            for est in (ref, com):
                for b in bad:
                    with pytest.raises(MissingInputError, match="needs joint_effort"):
                        est.update(b)
        a, e, c = ref.update(s), com.update(s), clean.update(s)
        assert_same(a, e, f"sample {i}")
        assert e.corner_forces_smoothed.tobytes() == c.corner_forces_smoothed.tobytes(), i
    assert com.last.corner_forces.tobytes() == clean.last.corner_forces.tobytes()


def test_arrays_changed_after_the_sample_was_built_raise_shape_errors(paper_walk):
    """A `Sample` whose arrays were replaced after it checked them: the compiled core
    reads no wrong length (ShapeError naming the field) and its state does not move."""
    robot = suralp_robot(paper_walk.env)
    samples = walk_samples(paper_walk)[:20]
    com = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware", core="compiled"))
    clean = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware", core="compiled"))
    for s in samples[:10]:
        com.update(s)
        clean.update(s)
    changes = (("gyro", np.zeros(4)), ("joint_vel", np.zeros(11)),
               ("joint_effort", np.zeros(13)), ("joint_pos", np.zeros((1, 12))))  # fmt: skip
    for name, value in changes:
        s = dataclasses.replace(samples[10])
        setattr(s, name, value)
        with pytest.raises(ShapeError, match=name):
            com.update(s)
    for s in samples[10:]:
        assert com.update(s).corner_forces.tobytes() == clean.update(s).corner_forces.tobytes()
