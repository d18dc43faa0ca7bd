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
