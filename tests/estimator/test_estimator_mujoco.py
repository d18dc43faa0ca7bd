"""Against MuJoCo: the test biped standing still and squatting on its corner spheres.

Truth: per-corner normal forces from ``mj_contactForce`` and the total contact wrench
about the CoM. Bounds were set from measured figures (noted at each assert).
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest
from estimator_biped import CORNERS, JOINTS, contact_wrench_about, load_model, simulate

from estimator import ContactForceEstimator, EstimatorConfig, RobotDescription, Sample
from estimator.dynamics import InverseDynamicsWrench, free_joint_wrench
from estimator.geometry import quat_to_mat


def _robot(model):
    return RobotDescription.from_mujoco(
        model, root_joint="root", joint_names=JOINTS, imu_site="imu",
        foot_sites=("right_sole", "left_sole"), contact_points_in_foot=CORNERS, friction=0.8,
    )  # fmt: skip


def _run(robot, rec, **cfg):
    preset = cfg.pop("preset", "paper")
    est = ContactForceEstimator(robot, EstimatorConfig.preset(preset, **cfg))
    out = []
    for r in rec:
        s = Sample(accelerometer=r["accelerometer"], gyro=r["gyro"], joint_pos=r["joint_pos"],
                   joint_vel=r["joint_vel"], contact=[True, True], dt_s=1e-3,
                   orientation=r["imu_quat"])  # fmt: skip
        out.append(est.update(s))
    return out


@pytest.fixture(scope="module", params=[0.0, 0.03], ids=["com_centred", "com_forward"])
def standing(request):
    model = load_model(trunk_com_x=request.param)
    return _robot(model), simulate(model, 200)


def test_model_mass_is_read_from_the_model(standing):
    robot, _ = standing
    assert robot.mass == pytest.approx(30 + 2 * (1 + 1 + 5 + 3 + 0.5 + 1.5 + 4 * 0.01))


@pytest.mark.parametrize(
    ("preset", "source", "corner_bound_n"),
    [
        ("paper", "filter", 2.5),  # measured 0.85 N / 1.46 N (W = 0.01 bias of QP 2)
        ("paper", "known", 2.5),
        ("full-dynamics", "filter", 0.1),  # measured 0.004 N / 0.014 N
    ],
)
def test_standing_still_matches_mg_and_contact_forces(standing, preset, source, corner_bound_n):
    robot, rec = standing
    est = _run(robot, rec, preset=preset, orientation_source=source)
    mg = robot.mass * 9.81
    for e, r in zip(est[-100:], rec[-100:], strict=True):
        assert e.found
        assert e.force_in_foot[:, 2].sum() == pytest.approx(mg, rel=0.01)  # measured -0.5%
        assert np.abs(e.corner_forces - r["corners"]).max() < corner_bound_n
    # the truth itself is consistent: the corners carry mg
    assert rec[-1]["corners"].sum() == pytest.approx(mg, rel=1e-3)


def test_inverse_dynamics_of_a_static_tilted_pose_is_pure_weight(biped_model, biped_robot):
    """Checks the free-joint rows' frames: a still robot, any base orientation and joint
    angles, needs exactly -m g through its CoM (zero moment about the CoM)."""
    rng = np.random.default_rng(0)
    dyn = InverseDynamicsWrench(biped_robot.kinematics, 40.0, 40.0)
    g = np.array([0.0, 0.0, -9.81])
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rot = quat_to_mat(q)
        joints = rng.uniform(-0.5, 0.5, size=12)
        dyn.reset()
        accel = rot.T @ -g  # specific force at rest, IMU frame
        for _ in range(3):
            d = dyn.target(q, rot, np.zeros(3), accel, joints, np.zeros(12), 1e-3, g)
        np.testing.assert_allclose(d[:3], -biped_robot.mass * g, atol=1e-8)
        np.testing.assert_allclose(d[3:], 0.0, atol=1e-8)


def _squat(t):
    a = 0.15 * (1 - np.cos(2 * np.pi * 1.5 * t))
    return np.r_[[0, 0, -a, 2 * a, -a, 0.0], [0.05 * np.sin(2 * np.pi * t), 0, -a, 2 * a, -a, 0.0]]


def test_full_dynamics_explains_the_ground_wrench_better_in_a_squat(biped_model):
    robot = _robot(biped_model)
    rec = simulate(biped_model, 800, targets=_squat)
    rms = {}
    for preset in ("paper", "full-dynamics"):
        est = _run(robot, rec, preset=preset, orientation_source="known")
        ef = np.array([e.target_wrench[:3] - r["force"] for e, r in zip(est, rec, strict=True)])
        em = np.array([e.target_wrench[3:] - r["moment"] for e, r in zip(est, rec, strict=True)])
        rms[preset] = (np.sqrt((ef[50:] ** 2).sum(1).mean()), np.sqrt((em[50:] ** 2).sum(1).mean()))
    # measured: force 25.7 -> 13.1 N RMS, moment about the CoM 6.8 -> 4.0 N*m RMS
    assert rms["full-dynamics"][0] < 0.7 * rms["paper"][0]
    assert rms["full-dynamics"][1] < 0.75 * rms["paper"][1]


def test_full_dynamics_without_encoder_velocities(standing):
    """Joint velocities differentiated from the encoder angles when not given."""
    robot, rec = standing
    est = ContactForceEstimator(robot, EstimatorConfig.preset("full-dynamics"))
    mg = robot.mass * 9.81
    for r in rec:
        s = Sample(accelerometer=r["accelerometer"], gyro=r["gyro"], joint_pos=r["joint_pos"],
                   contact=[True, True], dt_s=1e-3)  # fmt: skip
        e = est.update(s)
    assert e.found
    assert e.force_in_foot[:, 2].sum() == pytest.approx(mg, rel=1e-3)
    assert np.abs(e.corner_forces - rec[-1]["corners"]).max() < 0.5


def test_free_joint_rows_with_the_true_accelerations_are_the_contact_wrench(biped_model):
    """mj_inverse on a constraint-free copy, fed the simulator's own qacc, must give the
    summed contact wrench about the CoM (checks the frames of the free-joint rows)."""
    m = biped_model
    d = mujoco.MjData(m)
    free = copy.deepcopy(m)
    free.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    fd = mujoco.MjData(free)
    root = int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "root")])
    checked = 0
    for k in range(1200):
        d.ctrl[:] = 0.0 if k < 600 else _squat((k - 600) * 1e-3)
        mujoco.mj_step(m, d)
        if k < 600 or k % 50:
            continue
        mujoco.mj_forward(m, d)
        fd.qpos[:], fd.qvel[:], fd.qacc[:] = d.qpos, d.qvel, d.qacc
        mujoco.mj_inverse(free, fd)
        com = np.array(d.subtree_com[root])
        w = free_joint_wrench(fd.qfrc_inverse[:6], d.xmat[root].reshape(3, 3),
                              com - d.xpos[root])  # fmt: skip
        force, moment = contact_wrench_about(m, d, com)
        np.testing.assert_allclose(w[:3], force, atol=1e-6 * np.abs(force).max())
        np.testing.assert_allclose(w[3:], moment, atol=1e-6 * np.abs(force).max())
        checked += 1
    assert checked == 12


def test_qp2_fast_path_does_not_change_the_answer(biped_model):
    robot = _robot(biped_model)
    rec = simulate(biped_model, 300, targets=_squat)
    for preset in ("paper", "full-dynamics"):
        fast = _run(robot, rec, preset=preset)
        slow = _run(robot, rec, preset=preset, qp2_fast_path=False)
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_allclose(a.corner_forces, b.corner_forces, atol=1e-6)
            np.testing.assert_allclose(a.force_in_world, b.force_in_world, atol=1e-6)
