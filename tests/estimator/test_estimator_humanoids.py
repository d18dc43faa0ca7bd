"""The estimator on four synthetic bipeds unlike SURALP (issue 15), through the public
API and the CLI with no code edit: 5-joint legs and an unnamed free joint; a waist with
the IMU on the torso above it and arms fixed away from qpos0; different feet given as
body + offset; a waist below the floating base, shared by both legs. Truth: corner
spheres (``mj_contactForce``), and the simulator's own accelerations.

Bounds from ``python tests/estimator/humanoid_table.py`` (docs/results/humanoids.md),
noted at each assert.
"""

from __future__ import annotations

import copy
import warnings

import mujoco
import numpy as np
import pytest
from estimator_humanoids import BIPEDS, simulate
from humanoid_table import describe, evaluate, run

from estimator import (
    ConfigError,
    ContactForceEstimator,
    EstimatorConfig,
    EstimatorWarning,
    RobotDescription,
    Sample,
    load_estimates,
    save_samples,
    scaling,
)
from estimator.dynamics import InverseDynamicsWrench
from estimator.effort import leg_chains_of
from estimator.tools.cli import main


def test_descriptions_find_what_the_models_hold():
    light, waist, feet, shared = (describe(BIPEDS[n]()) for n in
                                  ("light-5dof", "waist-imu-torso", "different-feet",
                                   "shared-waist"))  # fmt: skip
    assert light.kinematics.root_joint == "#0"  # unnamed, found
    assert waist.kinematics.imu_chain == ("waist_yaw",) and not waist.kinematics.imu_on_root
    text = light.describe()
    assert "5 own joints" in text and "rank 5" in text
    assert not np.allclose(feet.contact_points[0], feet.contact_points[1])
    assert waist.kinematics.fixed_joints["right_shoulder"].tolist() == [0.3]
    chains = leg_chains_of(shared.kinematics)  # the waist below the base: on both legs
    waist_dof = shared.kinematics.model.joint("waist_yaw").dofadr[0]
    assert chains.shared.tolist() == [waist_dof] and chains.rank == (6, 6)
    assert shared.kinematics.imu_on_root and "shared by both legs: ['waist_yaw']" in (
        shared.describe()
    )


def test_unlisted_joints_are_warned_and_bad_fixed_values_raise():
    b = BIPEDS["waist-imu-torso"]()
    kw = dict(joint_names=b.joint_names, imu_site=b.imu_site, foot_sites=b.foot_frames,
              contact_points_in_foot=b.corners, friction=1.0)  # fmt: skip
    with pytest.warns(EstimatorWarning, match="right_shoulder"):
        RobotDescription.from_mujoco(b.model, **kw)
    with pytest.raises(ConfigError, match="both estimated and fixed"):
        RobotDescription.from_mujoco(b.model, fixed_joints={"waist_yaw": 0.0}, **kw)
    with pytest.raises(ConfigError, match="needs 1 finite"):
        RobotDescription.from_mujoco(b.model, fixed_joints={"right_shoulder": [0, 1]}, **kw)


def test_still_robot_with_imu_above_a_waist_needs_its_weight():
    """IMU on the torso, waist twisted, base tilted, at rest: inverse dynamics must give
    exactly -m g through the CoM (checks the IMU-below-joints kinematics)."""
    b = BIPEDS["waist-imu-torso"]()
    robot = describe(b)
    dyn = InverseDynamicsWrench(robot.kinematics)
    rng = np.random.default_rng(1)
    g = np.array([0.0, 0.0, -9.81])
    for _ in range(4):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q)
        rot = rot.reshape(3, 3)
        joints = rng.uniform(-0.4, 0.4, size=len(b.joint_names))
        dyn.reset()
        for _ in range(3):
            d = dyn.target(q, rot, np.zeros(3), rot.T @ -g, joints, np.zeros_like(joints),
                           1e-3, g)  # fmt: skip
        np.testing.assert_allclose(d[:3], -robot.mass * g, atol=1e-8)
        np.testing.assert_allclose(d[3:], 0.0, atol=1e-8)


@pytest.mark.parametrize("name", list(BIPEDS))
def test_scenario_samples_agree_with_the_simulators_dynamics(name):
    """Independent truth for the table: velocities differenced across samples are the
    simulator's own qacc (Euler), and Newton on the whole robot holds in every sample:
    the contact-free inverse dynamics of the recorded (qpos, qvel, qacc) needs a
    vertical force equal to the sum of the corner spheres' normal forces (level floor).
    A sample recorded as ``mj_forward`` after the step broke the first by ~100% RMS."""
    b = BIPEDS[name]()
    rec = simulate(b, 0.3, settle_s=0.2)
    diff = np.diff(rec["qvel"], axis=0) / 1e-3
    scale = np.abs(rec["qacc"]).max()
    np.testing.assert_allclose(diff, rec["qacc"][:-1], rtol=0, atol=1e-8 * scale)
    m = copy.deepcopy(b.model)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    free = next(j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE)
    fz = np.empty(len(rec["t_s"]))
    for k in range(len(fz)):
        d.qpos[:], d.qvel[:], d.qacc[:] = rec["qpos"][k], rec["qvel"][k], rec["qacc"][k]
        mujoco.mj_inverse(m, d)
        fz[k] = d.qfrc_inverse[m.jnt_dofadr[free] + 2]
    weight = b.model.body_subtreemass[1] * 9.81
    np.testing.assert_allclose(fz, rec["corners"].sum(axis=1), rtol=0, atol=1e-6 * weight)


@pytest.fixture(scope="module", params=list(BIPEDS))
def figures(request):
    return request.param, evaluate(request.param)


@pytest.mark.parametrize("core", ["compiled", "python"])
def test_a_fresh_estimator_keeps_both_standing_feet_down(core):
    """The first sample of a standing robot: there is no previous estimate yet, so the
    QP-1 "off" test (the last estimate's foot loads) must not read the all-zero
    placeholder as two unloaded feet (it did: one foot dropped, the other given the
    whole weight). Truth: the simulator's per-foot normal forces."""
    b = BIPEDS["different-feet"]()
    robot = describe(b)
    rec = simulate(b, duration_s=0.01)
    est = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware", core=core))
    nr = robot.corner_counts[0]
    for i in range(3):
        e = est.update(Sample(
            accelerometer=rec["accelerometer"][i], gyro=rec["gyro"][i],
            joint_pos=rec["joint_pos"][i], joint_vel=rec["joint_vel"][i],
            joint_effort=rec["joint_effort"][i], contact=rec["planned"][i], dt_s=1e-3,
        ))  # fmt: skip
        assert e.found and e.contact.tolist() == rec["true_contact"][i].tolist() == [True, True]
        true = rec["corners"][i]
        got = e.corner_forces
        np.testing.assert_allclose([got[:nr].sum(), got[nr:].sum()],
                                   [true[:nr].sum(), true[nr:].sum()],
                                   atol=0.01 * robot.weight_n)  # fmt: skip


# effort-aware / wrench floor: the target, 1.2x. Measured 0.77-0.93x, and 1.18x
# on different-feet, whose floor is the smallest (0.17% of m g; docs/humanoids.md says
# where the rest sits: 40 ms around the right foot's lift-off and touchdown)
OVER_FLOOR = 1.2


@pytest.mark.slow
def test_estimates_on_each_synthetic_biped(figures):
    name, r = figures
    # measured (docs/results/humanoids.md): effort-aware 0.21-0.43% of m g, paper 3.3-4.6%:
    # 0.04-0.07x paper, 0.13x on uneven-feet, whose six-point foot leaves a larger floor
    ea = r["effort-aware"]["corner_rmse_pct_mg"]
    assert ea < 0.15 * r["paper"]["corner_rmse_pct_mg"]
    assert r["effort_aware_over_floor"] <= OVER_FLOOR
    for v in ("paper", "full-dynamics", "effort-aware"):
        assert r[v]["not_found"] == 0
    # measured 99.65-99.73% (the plan: 99.23-99.35%): the 99% target
    assert r["effort-aware"]["contact_agreement"] >= 0.99


def test_cli_runs_a_synthetic_biped_from_a_spec(tmp_path):
    b = BIPEDS["different-feet"]()
    robot = describe(b)
    rec = simulate(b, 0.3, settle_s=0.2)
    samples = [Sample(accelerometer=rec["accelerometer"][i], gyro=rec["gyro"][i],
                      joint_pos=rec["joint_pos"][i], joint_vel=rec["joint_vel"][i],
                      joint_effort=rec["joint_effort"][i], contact=rec["planned"][i],
                      dt_s=1e-3) for i in range(len(rec["t_s"]))]  # fmt: skip
    log, out, spec = tmp_path / "log.npz", tmp_path / "est.npz", tmp_path / "robot.toml"
    save_samples(log, samples, joint_names=b.joint_names)
    mujoco.mj_saveLastXML(str(tmp_path / "robot.xml"), b.model)
    feet = "".join(
        f'[feet.{s}]\nbody = "{f.body}"\npos = {list(f.pos)}\npoints = {b.corners[i].tolist()}\n'
        for i, (s, f) in enumerate(zip(("right", "left"), b.foot_frames, strict=True))
    )
    joints = list(b.joint_names)
    spec.write_text(f'model = "robot.xml"\nimu_site = "{b.imu_site}"\nfriction = 1.0\n'
                    f"joints = {joints}\n{feet}")  # fmt: skip
    assert main(["run", str(log), "--robot", str(spec), "--out", str(out),
                 "--preset", "effort-aware"]) == 0  # fmt: skip
    ref = run(robot, rec, EstimatorConfig.preset("effort-aware"))
    got = load_estimates(out)["corner_forces_smoothed"]
    np.testing.assert_allclose(got, ref["corners"], atol=1e-6)
    assert main(["describe", "--robot", str(spec)]) == 0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('imu_site = "imu"\nfriction = 1.0\n', "missing 'model'"),
        ('model = "robot.xml"\nimu_site = "imu"\nfriction = 1.0\nfeet = {}\n', "[feet.right]"),
        ("model = ", "robot spec"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, capsys, text, message):
    spec = tmp_path / "robot.toml"
    spec.write_text(text)
    log = tmp_path / "log.npz"
    save_samples(log, [Sample(accelerometer=[0, 0, 9.81], gyro=[0, 0, 0], joint_pos=[0.0],
                              contact=[True, True], dt_s=1e-3)])  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["run", str(log), "--robot", str(spec), "--out", str(tmp_path / "e.npz")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_cli_without_a_spec_names_what_is_missing(tmp_path, capsys):
    log = tmp_path / "log.npz"
    save_samples(log, [Sample(accelerometer=[0, 0, 9.81], gyro=[0, 0, 0], joint_pos=[0.0],
                              contact=[True, True], dt_s=1e-3)])  # fmt: skip
    assert main(["run", str(log), "--model", "x.xml", "--out", str(tmp_path / "e.npz")]) == 2
    assert "--imu-site" in capsys.readouterr().err


def test_differentiation_cutoffs_scale_with_the_legs():
    """Hip-to-sole length from the kinematics against the builder's own numbers (light-5dof:
    thigh 0.18 + shank 0.18 + ankle 0.04 m, straight at qpos0), and the cut-off rule:
    40 Hz at SURALP's 0.674 m, sqrt(0.674 / L) times that elsewhere; a given value wins."""
    robot = describe(BIPEDS["light-5dof"]())
    assert scaling.leg_length_m(robot.kinematics) == pytest.approx(0.40, abs=1e-9)
    f = scaling.differentiation_cutoff_hz(robot, None)
    assert f == pytest.approx(40.0 * np.sqrt(0.674 / 0.40))
    est = ContactForceEstimator(robot, EstimatorConfig.preset("full-dynamics"))
    assert est.dynamics._qdd.cutoff_hz == est.dynamics._alpha.cutoff_hz == pytest.approx(f)
    assert scaling.differentiation_cutoff_hz(robot, 25.0) == 25.0
    with pytest.raises(ConfigError, match="joint_acc_cutoff_hz"):
        EstimatorConfig.preset("full-dynamics", joint_acc_cutoff_hz=-1.0)
