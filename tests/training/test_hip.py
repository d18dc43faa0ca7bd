"""The hip strategy as an action (`training.hip`, `FootstepAnkleTask.trunk_tilt_rad`)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from suralp_env import substeps
from training.actions import tilt_rotation
from training.controllers import ZeroAction, _task
from training.experiment import ARM, PRESETS, make_arm_env
from training.hip import TiltCompensated, TrunkTiltTask, legs_frame

B = {"attitude_kp": 0.02, "kp": 0.5, "kd_s": 0.4}
# a push-free 1.2 s walk: double support until the first swing (the right foot) at 0.5 s
CALM = dataclasses.replace(
    PRESETS["quick"], task_overrides=(("max_episode_steps", 120), ("pushes_per_episode", 0))
)


def _pitch_roll(quat_wxyz: np.ndarray) -> tuple[float, float]:
    """The trunk's (pitch, roll) in `tilt_rotation`'s convention from its simulated
    orientation: R e_z = (sin p cos r, -sin r, cos p cos r)."""
    w, x, y, z = quat_wxyz
    up = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    return float(np.arctan2(up[0], up[2])), float(np.arcsin(-up[1]))


def test_an_upright_trunk_is_the_task_and_b_bit_for_bit():
    env, ctrl = make_arm_env(ARM["imu-ankle"], CALM, B)
    hip, ctrl_h = make_arm_env(ARM["imu-ankle"], CALM, B)
    hip = TrunkTiltTask(hip)
    ctrl_h = TiltCompensated(ctrl_h, hip)
    o, _ = env.reset(seed=3)
    oh, _ = hip.reset(seed=3)
    for _ in range(100):
        a, ah = ctrl(o), ctrl_h(oh)
        np.testing.assert_array_equal(a, ah[:4])
        assert not ah[4:].any()
        o, r, *_ = env.step(a)
        oh, rh, _, _, info = hip.step(ah)
        np.testing.assert_array_equal(o, oh[:-4])
        assert r == rh and not oh[-4:].any() and not info["trunk_tilt_rad"].any()


@pytest.mark.parametrize(("u", "axis"), [(1.0, 0), (-1.0, 0), (1.0, 1), (-0.6, 1)])
def test_the_simulated_trunk_takes_the_commanded_tilt(u, axis):
    """Standing in double support, a held tilt command turns the simulated trunk (its
    free joint's orientation, not the command) against the simulated feet to within
    0.01 rad of it in 0.3 s, the other axis within 0.01 rad of the feet's. (Against the
    world the whole robot also rocks on its soles, by up to 0.035 rad here.)"""
    env, _ = make_arm_env(ARM["imu-ankle"], CALM, B)
    env = TrunkTiltTask(env, tilt_scale_rad=0.15)
    env.reset(seed=3)
    a = np.zeros(6)
    a[4 + axis] = u
    for _ in range(30):
        obs, _, term, _, info = env.step(a)
        assert not term
    want = 0.15 * u
    assert info["trunk_tilt_rad"][axis] == pytest.approx(want, abs=1e-3)
    truth = substeps(env)["truth"]
    trunk = np.array(_pitch_roll(truth["base_quat"][-1]))
    feet = np.mean([_pitch_roll(q) for q in truth["foot_quat"][-1]], axis=0)
    got = trunk - feet
    assert got[axis] == pytest.approx(want, abs=0.01)
    assert abs(got[1 - axis]) < 0.01
    # what (b) is fed, the legs' frame from the IMU's attitude filter, reads the simulated
    # trunk's tilt less the commanded one (the lean the walker did not ask for: the feet
    # rocking, the servos yielding), not the commanded tilt
    s = env.observation_structure
    g = legs_frame(obs, s)[s["gravity"]].astype(np.float64)
    seen = np.array([np.arctan2(g[0], -g[2]), np.arctan2(-g[1], -g[2])])
    np.testing.assert_allclose(seen, trunk - info["trunk_tilt_rad"], atol=0.004)


@pytest.mark.parametrize("tilt", [(0.15, 0.0), (0.0, 0.15), (-0.1, 0.1)])
def test_the_ik_turns_the_hips_with_the_trunk_and_keeps_the_feet(tilt):
    """MuJoCo's forward kinematics of the commanded pose (the trunk at its planned origin,
    turned by the tilt; the joints at the reference plus the task's offsets) puts both
    feet where the upright pose puts them, flat, and moves the trunk's CoM (0.17 m above
    the origin) by 0.17 sin(tilt) along the lean; the whole CoM moves the same way by
    less (the legs lean back under the hips)."""
    env, _ = make_arm_env(ARM["imu-ankle"], CALM, B)
    env.reset(seed=3)
    task, inner = _task(env), env.unwrapped
    m, d = inner.model, mujoco.MjData(inner.model)
    k = 30
    feet_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{side}_foot")
                for side in ("right", "left")]  # fmt: skip
    trunk_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")

    def pose(t):
        task._reset_state()
        task.trunk_tilt_rad = np.array(t, dtype=float)
        q = inner.reference.q[k] + task.joint_offsets(k)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, tilt_rotation(np.array(t, dtype=float)).ravel())
        d.qpos[:3], d.qpos[3:7], d.qpos[7:19] = inner.reference.trunk_pos[k], quat, q
        mujoco.mj_kinematics(m, d)
        com = (m.body_mass[:, None] * d.xipos).sum(axis=0) / m.body_mass.sum()
        feet = np.array([d.xpos[i] for i in feet_ids]), np.array([d.xmat[i] for i in feet_ids])
        return feet, d.xipos[trunk_id].copy(), com

    (p0, r0), trunk0, com0 = pose((0.0, 0.0))
    (p, r), trunk, com = pose(tilt)
    np.testing.assert_allclose(p, p0, atol=1e-6)
    np.testing.assert_allclose(r, r0, atol=1e-6)
    lean = np.array([np.sin(tilt[0]) * np.cos(tilt[1]), -np.sin(tilt[1])])  # R e_z, x and y
    np.testing.assert_allclose((trunk - trunk0)[:2], 0.17 * lean, atol=1e-4)
    along = (com - com0)[:2] @ lean / np.linalg.norm(lean)
    assert 0.3 * 0.17 * np.linalg.norm(lean) < along < 0.17 * np.linalg.norm(lean)


def test_the_legs_frame_removes_the_commanded_tilt_only():
    """`TiltCompensated` turns the observed gravity by the commanded tilt and takes the
    commanded rate off the gyro: a trunk exactly at its command reads upright and still;
    a lean beyond the command reads as that lean."""
    env, _ = make_arm_env(ARM["imu-ankle"], CALM, B)
    env = TrunkTiltTask(env)
    s = env.observation_structure
    seen = []
    comp = TiltCompensated(lambda obs: seen.append(obs) or np.zeros(4), env)
    tilt, rate = np.array([0.12, -0.05]), np.array([0.8, -0.3])
    for extra in (0.0, 0.02):
        obs = np.zeros(env.observation_space.shape, dtype=np.float32)
        actual = tilt_rotation(tilt + np.array([extra, 0.0]))
        obs[s["gravity"]] = actual.T @ np.array([0.0, 0.0, -1.0])  # gravity in trunk axes
        obs[s["gyro"]] = [rate[1], rate[0], 0.0]  # roll rate about x, pitch rate about y
        obs[s["trunk_tilt"]], obs[s["trunk_tilt_rate"]] = tilt, rate
        assert comp(obs).shape == (6,)
        g, w = seen[-1][s["gravity"]], seen[-1][s["gyro"]]
        np.testing.assert_allclose(w, 0.0, atol=1e-6)
        pitch = np.arctan2(g[0], -g[2])  # (b)'s reading of the lean
        assert pitch == pytest.approx(extra, abs=2e-3)
        assert seen[-1].size == s["trunk_tilt"].start


def test_bad_settings_and_actions_are_refused():
    env, _ = make_arm_env(ARM["imu-ankle"], CALM, B)
    with pytest.raises(ValueError, match="tilt_scale_rad"):
        TrunkTiltTask(env, tilt_scale_rad=0.0)
    with pytest.raises(ValueError, match="tilt_filter_alpha"):
        TrunkTiltTask(env, tilt_filter_alpha=1.5)
    with pytest.raises(ValueError, match="TrunkTiltTask env"):
        TiltCompensated(ZeroAction(), env)
    hip = TrunkTiltTask(env)
    with pytest.raises(ValueError, match="4-dim"):
        TrunkTiltTask(hip)
    hip.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        hip.step(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        hip.step(np.array([0, 0, 0, 0, np.nan, 0]))
    obs, _ = hip.reset(seed=0)
    with pytest.raises(ValueError, match="TrunkTiltTask observation"):
        legs_frame(obs[:-4], hip.observation_structure)  # the task's, not the hip env's
    with pytest.raises(ValueError, match="4 components"):
        TiltCompensated(lambda o: np.zeros(5), hip)(obs)


def test_a_held_full_trunk_command_shakes_the_stance_and_none_does_not():
    """`training.tools.rl_hip_lever` from the simulator's contact truth: standing still
    the support force stays within 10% of the weight; a held full pitch command unloads
    the feet (below half the weight) and drives the CoP beyond 0.1 m from the sole's
    centre within 0.1 s."""
    from training.tools.rl_hip_lever import lever_row

    calm = lever_row(0.0, 0, 10)
    assert 0.9 < calm["support_min_weights"] <= calm["support_max_weights"] < 1.1
    hard = lever_row(1.0, 0, 10)
    assert hard["support_min_weights"] < 0.5 and hard["support_max_weights"] > 1.5
    assert max(abs(v) for v in hard["cop_range_m"]) > 0.1
