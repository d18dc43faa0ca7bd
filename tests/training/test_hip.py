"""The hip strategy as an action (`training.hip`, `FootstepAnkleTask.trunk_tilt_rad`)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from suralp_env import substeps
from training.actions import tilt_rotation
from training.controllers import ZeroAction
from training.experiment import ARM, PRESETS, make_arm_env
from training.hip import TiltCompensated, TrunkTiltTask

B = {"attitude_kp": 0.02, "kp": 0.5, "kd_s": 0.4}
# a push-free 0.6 s stand: double support until the first swing at 0.5 s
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
        _, _, term, _, info = env.step(a)
        assert not term
    want = 0.15 * u
    assert info["trunk_tilt_rad"][axis] == pytest.approx(want, abs=1e-3)
    truth = substeps(env)["truth"]
    trunk = np.array(_pitch_roll(truth["base_quat"][-1]))
    feet = np.mean([_pitch_roll(q) for q in truth["foot_quat"][-1]], axis=0)
    got = trunk - feet
    assert got[axis] == pytest.approx(want, abs=0.01)
    assert abs(got[1 - axis]) < 0.01


def test_a_forward_trunk_moves_the_whole_robots_com_forward():
    """With the feet held, a trunk pitched forward by 0.15 rad carries its CoM (79 kg, 0.17 m
    above the turning point) forward and the hips (0.10 m below it) back: the whole CoM
    moves forward by (79 * 0.17 - 35 * 0.05) * 0.15 / 114 ~ 1.5 cm or more (the trunk's
    origin yields forward too under the servos). The walker alone, so no ankle answers."""
    shifts = {}
    for u in (0.0, 1.0):
        env, _ = make_arm_env(ARM["imu-ankle"], CALM, B)
        env = TrunkTiltTask(env)
        ctrl = ZeroAction()
        o, _ = env.reset(seed=3)
        for _ in range(45):
            a = np.append(ctrl(o), [u, 0.0])
            o, *_ = env.step(a)
        shifts[u] = substeps(env)["truth"]["com_pos"][-1, 0]
    assert shifts[1.0] - shifts[0.0] > 0.015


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
