"""The compiled core (``estimator/compiled.py``) against the Python reference pipeline
(``core="python"``) on whole walks: the same corner forces to 1e-6 N, the same contact
flags, reasons and active constraints, sample by sample; and the batch entry point
against the single-sample one. The reference is itself tested against the simulator
(test_estimator_suralp_walk.py and others); here the truth is the reference."""

from __future__ import annotations

import copy
import dataclasses
import pickle
import subprocess
import sys

import numpy as np
import pytest
from compiled_pairs import (
    PRESETS,
    TOL_N,
    assert_same,
    pair,
    run_batches,
    run_both,
    walk_samples,
)
from estimator_humanoids import BIPEDS, simulate
from humanoid_table import describe

from estimator import (
    ConfigError,
    ContactForceEstimator,
    Estimate,
    EstimatorConfig,
    RobotDescription,
    Sample,
)
from wrappers.suralp import suralp_robot


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_noiseless_walk_matches_the_reference(paper_walk, preset):
    robot = suralp_robot(paper_walk.env)
    assert len(run_both(robot, preset, walk_samples(paper_walk)[:4000])) == 4000


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_noisy_pushed_walk_matches_the_reference(noisy_push_walk, preset):
    robot = suralp_robot(noisy_push_walk.env)
    run_both(robot, preset, walk_samples(noisy_push_walk))


@pytest.mark.slow
@pytest.mark.parametrize(
    "overrides",
    [
        dict(contact_source="estimated"),  # efforts in the sample: effort-implied loads
        dict(qp1_constraints="cwc"),
        dict(orientation_source="auto", qp2_fast_path=False, project_cop_into_hull=False),
        dict(literal_cost=True, paper_cop_sign=True, symmetric_cop_box=True),
        dict(swing_as_equalities=True, ds_com_share_weight=1e-3, qp2_mode="scaled"),
    ],
    ids=["estimated", "cwc", "no-fast-path", "literal", "swing-eq-share-scaled"],
)
def test_variants_match_the_reference(noisy_push_walk, overrides):
    robot = suralp_robot(noisy_push_walk.env)
    run_both(robot, "paper", walk_samples(noisy_push_walk)[:1500], **overrides)


@pytest.mark.slow
def test_estimated_contacts_from_kinematics_alone(noisy_push_walk):
    robot = suralp_robot(noisy_push_walk.env)
    samples = walk_samples(noisy_push_walk, efforts=False)[:1500]
    run_both(robot, "paper", samples, contact_source="estimated")


@pytest.mark.slow
def test_six_contact_points_per_foot(noisy_push_walk):
    env = noisy_push_walk.env.unwrapped
    pts = np.asarray(env.robot.contact_points_in_foot)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid = 0.5 * (lo + hi)
    six = np.array([lo, [mid[0], lo[1]], [hi[0], lo[1]], hi, [mid[0], hi[1]], [lo[0], hi[1]]])
    base = suralp_robot(env)
    robot = RobotDescription(base.mass, six, base.friction, base.kinematics, base.gravity)
    samples = walk_samples(noisy_push_walk)[:1500]
    for preset in PRESETS:
        run_both(robot, preset, samples)


def _biped_samples(rec: dict) -> list[Sample]:
    return [
        Sample(accelerometer=rec["accelerometer"][i], gyro=rec["gyro"][i],
               joint_pos=rec["joint_pos"][i], joint_vel=rec["joint_vel"][i],
               joint_effort=rec["joint_effort"][i], orientation=rec["imu_quat"][i],
               contact=rec["planned"][i], dt_s=1e-3)
        for i in range(len(rec["t_s"]))
    ]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BIPEDS))
def test_synthetic_bipeds_match_the_reference(name):
    """5-joint legs, a waist with the IMU above it, feet as body + offset, feet of
    different shapes and of different contact-point counts."""
    b = BIPEDS[name]()
    robot = describe(b)
    samples = _biped_samples(simulate(b, duration_s=1.5))
    for preset in PRESETS:
        run_both(robot, preset, samples)
    run_both(robot, "effort-aware", samples, orientation_source="known")


@pytest.fixture(scope="module")
def uneven_feet():
    """``uneven-feet`` (4 contact points on the right foot, 6 on the left): its
    description and the whole scenario's samples (double support, the weight on the
    left foot, the right foot lifted and put back)."""
    b = BIPEDS["uneven-feet"]()
    return describe(b), _biped_samples(simulate(b))


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_feet_of_different_point_counts_match_the_reference_on_the_whole_scenario(
    uneven_feet, preset
):
    """Every contact pattern of QP 1 and QP 2 (right only, left only, both), each
    foot's corners in its slice: `update_arrays` on the whole scenario, `update` from
    the weight shift to the end."""
    robot, samples = uneven_feet
    assert robot.corner_counts == (4, 6)
    contacts: list = []
    reasons = run_batches(robot, preset, samples, k=10, contacts=contacts)
    assert "flight" not in reasons
    assert {(False, True), (True, True)} <= set(contacts)  # the left foot alone, and both
    run_both(robot, preset, samples[3000:])


def _bad(s: Sample, k: int) -> Sample:
    """Sample ``s`` spoiled in one of the ways the estimator handles (by index ``k``)."""
    kind = k % 9
    if kind < 5:
        field = ("accelerometer", "gyro", "joint_pos", "joint_vel", "orientation")[kind]
        v = getattr(s, field)
        v = np.array([1.0, 0, 0, 0]) if v is None else v.copy()
        v[min(1, len(v) - 1)] = (np.nan, np.inf, -np.inf)[k % 3]
        return dataclasses.replace(s, **{field: v})
    if kind == 5:
        return dataclasses.replace(s, dt_s=np.inf)
    if kind == 6:
        return dataclasses.replace(s, joint_pos=np.full_like(s.joint_pos, 1e308))  # overflows
    if kind == 7:  # (a missing joint_effort raises before either path: not a glitch)
        return dataclasses.replace(s, joint_effort=np.full_like(s.joint_pos, np.inf))
    return dataclasses.replace(s, joint_effort=np.full_like(s.joint_pos, np.nan))  # QP fails


def _spoiled(samples: list[Sample]) -> list[Sample]:
    """``samples`` with every 37th spoiled by `_bad` (each kind of glitch in turn)."""
    return [_bad(s, i // 37) if i % 37 == 5 else s for i, s in enumerate(samples)]


@pytest.mark.parametrize("preset", PRESETS)
def test_bad_inputs_are_handled_as_the_reference_does(paper_walk, preset):
    robot = suralp_robot(paper_walk.env)
    reasons = run_both(robot, preset, _spoiled(walk_samples(paper_walk)[:600]))
    assert sum(r.startswith(("non-finite", "implausible", "QP")) for r in reasons) >= 9


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
def test_bad_inputs_on_feet_of_different_point_counts(uneven_feet, preset):
    """Glitches in single support (the right foot lifted: the left foot's six corners
    alone) and in double support, one sample at a time and in batches."""
    robot, samples = uneven_feet
    spoiled = _spoiled(samples[3300:4300])
    for run in (run_both, run_batches):
        reasons = run(robot, preset, spoiled)
        assert sum(r.startswith(("non-finite", "implausible", "QP")) for r in reasons) >= 20


def test_known_orientation_holds_match(paper_walk):
    robot = suralp_robot(paper_walk.env)
    ref, com = pair(robot, "paper", orientation_source="known")
    for i, s in enumerate(walk_samples(paper_walk)[:50]):
        q = np.zeros(4) if i == 20 else (None if i == 30 else np.array([1.0, 0, 0, 0]))
        s = dataclasses.replace(s, orientation=q)
        assert_same(ref.update(s), com.update(s), f"sample {i}")


def test_batch_entry_point_equals_single_samples(paper_walk):
    """update_arrays on a control step's substeps == update() per Sample, bit for bit."""
    robot = suralp_robot(paper_walk.env)
    single = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    batch = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    s, dt, k = paper_walk.sensors, 1e-3, 10
    for j in range(0, 500, k):
        sl = slice(j, j + k)
        b = batch.update_arrays(
            s["accelerometer"][sl], s["gyro"][sl], s["joint_pos"][sl],
            paper_walk.planned_contact[sl], dt, joint_vel=s["joint_vel"][sl],
            joint_effort=s["joint_effort"][sl],
        )  # fmt: skip
        assert b.corner_forces.shape == (k, 8) and b.failures == 0
        for i in range(k):
            e = single.update(Sample(
                accelerometer=s["accelerometer"][j + i], gyro=s["gyro"][j + i],
                joint_pos=s["joint_pos"][j + i], joint_vel=s["joint_vel"][j + i],
                joint_effort=s["joint_effort"][j + i], contact=paper_walk.planned_contact[j + i],
                dt_s=dt))  # fmt: skip
            got = b.estimate(i)
            for name in ("corner_forces", "corner_forces_smoothed", "force_in_world",
                         "moment_in_world", "cop_in_foot", "contact"):  # fmt: skip
                np.testing.assert_array_equal(getattr(e, name), getattr(got, name))
            assert e.active_constraints == got.active_constraints == b.active_constraints(i)
            np.testing.assert_array_equal(e.force_in_world, b.force_in_world[i])
            # the one-row readers (the estimated wrapper's) against the field views
            for smoothed, name in ((False, "corner_forces"), (True, "corner_forces_smoothed")):
                row = b.corners_of(i - k if i % 2 else i, smoothed)
                np.testing.assert_array_equal(row, getattr(b, name)[i])
                assert row.base is None  # a copy, not a view of the buffer
            assert b.contact_of(i).dtype == bool
            np.testing.assert_array_equal(b.contact_of(i), b.contact[i])
    np.testing.assert_array_equal(batch.last.corner_forces, single.last.corner_forces)


def test_single_estimates_read_lazily_equal_the_batch_and_copy_as_plain(paper_walk):
    """update()'s estimate (arrays made when first read) holds the batch path's values
    and types field for field, whatever is read first; copies, pickles and
    dataclasses.replace give whole estimates; the arrays are its own (the next
    update does not move them)."""
    robot = suralp_robot(paper_walk.env)
    single = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    batch = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    s, n = paper_walk.sensors, 120
    b = batch.update_arrays(s["accelerometer"][:n], s["gyro"][:n], s["joint_pos"][:n],
                            paper_walk.planned_contact[:n], 1e-3, joint_vel=s["joint_vel"][:n],
                            joint_effort=s["joint_effort"][:n])  # fmt: skip
    names = [f.name for f in dataclasses.fields(Estimate)]
    kept = []
    for i in range(n):
        e = single.update(Sample(
            accelerometer=s["accelerometer"][i], gyro=s["gyro"][i], joint_pos=s["joint_pos"][i],
            joint_vel=s["joint_vel"][i], joint_effort=s["joint_effort"][i],
            contact=paper_walk.planned_contact[i], dt_s=1e-3))  # fmt: skip
        assert isinstance(e, Estimate)
        order = names[i % len(names) :] + names[: i % len(names)]  # a different first read
        want = b.estimate(i)
        for name in order:
            got, exp = getattr(e, name), getattr(want, name)
            assert type(got) is type(exp), name
            if name in ("solve_time_us", "update_time_us"):  # timings: this call's own
                assert got >= 0.0
            elif isinstance(got, np.ndarray):
                assert got.dtype == exp.dtype and got.shape == exp.shape, name
                np.testing.assert_array_equal(got, exp, err_msg=name)
            else:
                assert got == exp, name
        kept.append((e, e.corner_forces.copy()))
    for e, forces in kept[-5:]:
        np.testing.assert_array_equal(e.corner_forces, forces)
        for other in (copy.deepcopy(e), pickle.loads(pickle.dumps(e)),
                      dataclasses.replace(e, reason="x")):  # fmt: skip
            assert other.reason in (e.reason, "x")
            np.testing.assert_array_equal(other.corner_forces, forces)
            np.testing.assert_array_equal(other.moment_in_world, e.moment_in_world)
            assert other.active_constraints == e.active_constraints


def test_a_sample_changed_after_its_checks_is_refused_by_name(paper_walk):
    robot = suralp_robot(paper_walk.env)
    est = ContactForceEstimator(robot, EstimatorConfig.preset("paper"))
    smp = Sample(accelerometer=[0, 0, 9.81], gyro=np.zeros(3), joint_pos=np.zeros(12),
                 joint_vel=np.zeros(12), contact=[True, True], dt_s=1e-3)  # fmt: skip
    smp.joint_vel = np.zeros(11)
    with pytest.raises(ValueError, match="joint_vel"):
        est.update(smp)


def test_batch_entry_point_refuses_bad_shapes_and_the_python_path(paper_walk):
    robot = suralp_robot(paper_walk.env)
    est = ContactForceEstimator(robot, EstimatorConfig.preset("paper"))
    s = paper_walk.sensors
    with pytest.raises(ValueError, match=r"joint_pos: expected shape \(2, 12\)"):
        est.update_arrays(s["accelerometer"][:2], s["gyro"][:2], s["joint_pos"][:2, :11],
                          paper_walk.planned_contact[:2], 1e-3)  # fmt: skip
    py = ContactForceEstimator(robot, EstimatorConfig.preset("paper", core="python"))
    with pytest.raises(ConfigError, match="compiled core"):
        py.update_arrays(s["accelerometer"][:2], s["gyro"][:2], s["joint_pos"][:2],
                         paper_walk.planned_contact[:2], 1e-3)  # fmt: skip


def test_unsupported_configs_run_the_python_path(biped_robot):
    est = ContactForceEstimator(biped_robot, EstimatorConfig.preset("paper", solver="osqp"))
    assert est.core is None and "osqp" in est.core_unsupported
    with pytest.raises(ConfigError, match="core='compiled' cannot run"):
        ContactForceEstimator(biped_robot, EstimatorConfig.preset("paper", method="pinv",
                                                                  core="compiled"))  # fmt: skip


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_mid_walk_continue_identically(paper_walk, how):
    robot = suralp_robot(paper_walk.env)
    samples = walk_samples(paper_walk)[:400]
    est = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
    assert est.core is not None
    for s in samples[:200]:
        est.update(s)
    twin = copy.deepcopy(est) if how == "deepcopy" else pickle.loads(pickle.dumps(est))
    for s in samples[200:]:
        a, b = est.update(s), twin.update(s)
        np.testing.assert_array_equal(a.corner_forces_smoothed, b.corner_forces_smoothed)


def test_daqp_c_entry_point_agrees_with_the_daqp_module():
    from estimator import native

    assert native.daqp_layout_ok()


def test_a_spawned_worker_loads_the_compiled_core_from_the_cache(biped_robot):
    """The parent compiles (or loads) once; a fresh interpreter then finds every
    compiled function in numba's on-disk cache: no recompilation."""
    ContactForceEstimator(biped_robot, EstimatorConfig.preset("paper")).update(
        Sample(accelerometer=[0, 0, 9.81], gyro=np.zeros(3), joint_pos=np.zeros(12),
               joint_effort=np.zeros(12), contact=[True, True], dt_s=1e-3))  # fmt: skip
    code = (
        "import sys, time; t=time.perf_counter(); sys.path.insert(0, 'tests/estimator');"
        "import numpy as np; from estimator_biped import CORNERS, JOINTS, load_model;"
        "from estimator import *; from estimator.compiled import cache_stats;"
        "r = RobotDescription.from_mujoco(load_model(), root_joint='root', joint_names=JOINTS,"
        " imu_site='imu', foot_sites=('right_sole','left_sole'),"
        " contact_points_in_foot=CORNERS, friction=0.8);"
        "e = ContactForceEstimator(r, EstimatorConfig.preset('paper'));"
        "e.update(Sample(accelerometer=[0,0,9.81], gyro=np.zeros(3), joint_pos=np.zeros(12),"
        " joint_effort=np.zeros(12), contact=[True,True], dt_s=1e-3));"
        "hits, misses = cache_stats(); print(misses, hits)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=_repo_root())  # fmt: skip
    misses, hits = (int(v) for v in out.stdout.split()[-2:])
    assert misses == 0 and hits >= 1, out.stdout


def _repo_root():
    import pathlib

    return pathlib.Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_estimated_observation_uses_the_batch_path_and_matches_the_reference():
    import suralp_env
    from wrappers import EstimatedForceObservation

    envs = [
        EstimatedForceObservation(
            suralp_env.SuralpWalkEnv(info_level="substeps"),
            EstimatorConfig.preset("effort-aware", core=core),
        )
        for core in ("compiled", "python")
    ]  # fmt: skip
    assert envs[0].estimator.core is not None and envs[1].estimator.core is None
    obs = [env.reset(seed=1)[0] for env in envs]
    zero = np.zeros(envs[0].action_space.shape, dtype=np.float32)
    for _ in range(150):
        (o1, *_, i1), (o2, *_, i2) = (env.step(zero) for env in envs)
        key = "estimated_corner_forces_substeps"
        np.testing.assert_allclose(i1[key], i2[key], atol=TOL_N, rtol=0)
        assert i1["estimator_failures"] == i2["estimator_failures"]
        assert i1["estimator_reason"] == i2["estimator_reason"]
        np.testing.assert_allclose(o1, o2, atol=1e-4, rtol=0)
    assert obs[0].shape == obs[1].shape
