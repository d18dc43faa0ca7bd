"""The built model has the paper's Table II dimensions, mass, and Table I contact points."""

import mujoco
import numpy as np
import pytest

from suralp_env import constants as C
from suralp_env.kinematics import leg_ik
from suralp_env.model import TABLE_I_CORNERS_IN_FOOT, RobotParams, build_model, export_xml


@pytest.fixture(scope="module")
def standing():
    model = build_model()
    data = mujoco.MjData(model)
    data.qpos[2] = 0.10 + 0.28 + 0.27 + 0.124  # straight legs, soles at z = 0
    mujoco.mj_kinematics(model, data)
    return model, data


def test_total_mass_and_heavy_legs(standing):
    model, _ = standing
    total = model.body_subtreemass[model.body(C.TRUNK_BODY).id]
    assert total == pytest.approx(114.0, abs=1e-9)
    leg = sum(model.body(f"right_{b}").mass[0] for b in C.LEG_BODIES)
    assert leg / total > 0.10


def test_table_ii_lengths(standing):
    model, d = standing
    for side in C.SIDES:
        hip = d.body(f"{side}_hip_yaw_link").xpos
        knee = d.body(f"{side}_shank").xpos
        ankle = d.body(f"{side}_ankle_link").xpos
        sole = d.site(C.sole_site(side)).xpos
        assert np.linalg.norm(hip - knee) == pytest.approx(0.28)
        assert np.linalg.norm(knee - ankle) == pytest.approx(0.27)
        assert np.linalg.norm(ankle - sole) == pytest.approx(0.124)
        assert sole[2] == pytest.approx(0.0, abs=1e-12)


def test_contact_points_where_table_i_says(standing):
    model, d = standing
    r = RobotParams().contact_radius_m
    for side in C.SIDES:
        sole = d.site(C.sole_site(side)).xpos
        for k, (x, y) in enumerate(TABLE_I_CORNERS_IN_FOOT, start=1):
            g = d.geom(C.corner_name(side, k))
            assert g.xpos - sole == pytest.approx([x, y, r], abs=1e-12)
            # the sphere's lowest point is on the sole plane
            assert g.xpos[2] - model.geom(C.corner_name(side, k)).size[0] == pytest.approx(0.0)


def test_only_contact_points_collide():
    model = build_model()
    colliding = [model.geom(i).name for i in range(model.ngeom) if model.geom_contype[i]]
    assert sorted(colliding) == sorted(C.corner_name(s, k) for s in C.SIDES for k in range(1, 5))


def test_contact_point_count_is_a_parameter():
    pts = ((-0.1, 0.05), (0.1, 0.05), (-0.1, -0.05), (0.1, -0.05), (0.0, 0.0), (0.05, 0.0))
    model = build_model(RobotParams(contact_points_in_foot=pts))
    touch = [model.sensor(i).name for i in range(model.nsensor) if "touch" in model.sensor(i).name]
    assert len(touch) == 12


def test_bad_params_raise():
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        RobotParams(contact_points_in_foot=((0.0, 0.0, 0.0),))
    with pytest.raises(ValueError, match="upper_leg_m"):
        RobotParams(upper_leg_m=-0.1)


def test_sim_settings():
    model = build_model()
    assert model.opt.timestep == pytest.approx(0.001)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.nu == 12
    assert [model.actuator(i).name for i in range(12)] == list(C.JOINT_NAMES)


def test_export_roundtrip(tmp_path):
    path = tmp_path / "suralp.xml"
    export_xml(str(path))
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nq == 19 and model.nu == 12


def test_ik_inverts_mujoco_forward_kinematics(rng):
    """Analytic IK recovers random joint angles from MuJoCo's own FK."""
    model = build_model()
    d = mujoco.MjData(model)
    for _ in range(100):
        q = rng.uniform([-0.4, -0.4, -1.0, 0.2, -0.6, -0.4], [0.4, 0.4, 0.6, 1.8, 0.6, 0.4])
        side = int(rng.integers(2))
        quat = rng.normal(size=4)
        d.qpos[:] = 0
        d.qpos[3:7] = quat / np.linalg.norm(quat)
        d.qpos[7 + 6 * side : 13 + 6 * side] = q
        mujoco.mj_kinematics(model, d)
        s = C.SIDES[side]
        got = leg_ik(
            d.body(f"{s}_hip_yaw_link").xpos,
            d.body(f"{s}_ankle_link").xpos,
            d.body(f"{s}_foot").xmat.reshape(3, 3),
            d.body(C.TRUNK_BODY).xmat.reshape(3, 3),
            0.28,
            0.27,
        )
        np.testing.assert_allclose(got, q, atol=1e-9)


def test_params_take_arrays_and_lists():
    import gymnasium as gym

    from suralp_env.model import LinkInertia

    pts = TABLE_I_CORNERS_IN_FOOT * 0.9  # a numpy array, as users pass it
    robot = RobotParams(
        contact_points_in_foot=pts,
        imu_pos_in_trunk=np.array([0.0, 0.0, 0.12]),
        joint_limits_rad=[list(lim) for lim in RobotParams().joint_limits_rad],
        contact_solref=np.array([0.005, 1.0]),
        kp=np.float32(30000.0),
        foot=LinkInertia(np.array(3.0), [0.006, 0.0, -0.09], np.array([0.0063, 0.015, 0.02])),
    )
    assert robot.contact_points_in_foot == tuple(map(tuple, pts.tolist()))
    same = RobotParams(
        contact_points_in_foot=tuple(map(tuple, pts.tolist())), imu_pos_in_trunk=(0, 0, 0.12)
    )
    assert robot == same and hash(robot) == hash(same)
    env = gym.make("SuralpWalk-v0", robot=robot)  # raised "unhashable type" before
    env.reset(seed=0)
    m = env.unwrapped.model
    for k, (x, y) in enumerate(pts, start=1):  # the spheres sit where the array says
        geom = m.geom(C.corner_name("left", k))
        assert geom.pos[:2] == pytest.approx([x, y], abs=1e-12)
    assert m.site(C.IMU_SITE).pos == pytest.approx([0.0, 0.0, 0.12])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            dict(contact_points_in_foot=np.zeros((4, 3))),
            r"contact_points_in_foot must be of shape \(n, 2\), got shape \(4, 3\)",
        ),
        (
            dict(contact_points_in_foot=np.zeros((0, 2))),
            r"contact_points_in_foot must be of shape \(n, 2\)",
        ),
        (
            dict(contact_points_in_foot=[[0.1, 0.0], [0.2]]),
            r"contact_points_in_foot must be numbers, of shape \(n, 2\)",
        ),
        (
            dict(imu_pos_in_trunk=[0.0, 0.1]),
            r"imu_pos_in_trunk must be of shape \(3,\), got shape \(2,\)",
        ),
        (dict(joint_limits_rad=np.zeros((12, 2))), r"joint_limits_rad must be of shape \(6, 2\)"),
        (dict(contact_solref=(0.005, np.nan)), r"contact_solref must be finite"),
        (dict(kp=[1.0, 2.0]), r"RobotParams.kp must be a scalar"),
    ],
)
def test_bad_param_arrays_name_the_field_and_shape(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RobotParams(**kwargs)


def test_bad_link_inertia_names_the_field():
    from suralp_env.model import LinkInertia

    with pytest.raises(ValueError, match=r"LinkInertia.com must be of shape \(3,\)"):
        LinkInertia(1.0, (0.0, 0.0), (1.0, 1.0, 1.0))
    with pytest.raises(TypeError, match="RobotParams.trunk must be a LinkInertia"):
        RobotParams(trunk=(79.0, (0, 0, 0.17), (4.2, 3.2, 1.6)))
