"""SuralpWalk-v0: API, determinism, checkers, reward terms, bad input."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import suralp_env
from suralp_env import OBSERVATION_TABLE


def make(**kw):
    return gym.make("SuralpWalk-v0", **kw)


def test_registered_ids():
    env = gym.make("suralp_env:SuralpWalk-v0")
    assert env.spec.max_episode_steps * env.unwrapped.dt == pytest.approx(10.1)
    assert env.observation_space.dtype == np.float32
    assert env.action_space.shape == (12,)


def test_observation_structure_covers_table():
    env = make().unwrapped
    struct = env.observation_structure
    assert list(struct) == [row[0] for row in OBSERVATION_TABLE]
    assert sum(row[1] for row in OBSERVATION_TABLE) == env.observation_space.shape[0]
    obs, _ = env.reset(seed=0)
    # standing: the accelerometer reads +g along the trunk's z axis
    assert obs[struct["accelerometer"]][2] == pytest.approx(9.81, abs=0.3)


def test_step_info_by_level():
    """Default info: one value per step; the 1 kHz arrays in substeps(env), and in info
    too at info_level="substeps" (the same arrays). Small enough to cross a pipe."""
    lean, full = make(), make(info_level="substeps")
    lean.reset(seed=0)
    full.reset(seed=0)
    _, _, _, _, info = lean.step(np.zeros(12))
    _, _, _, _, info_full = full.step(np.zeros(12))
    assert not set(suralp_env.stepinfo.SUBSTEP_KEYS) & set(info)
    assert set(info_full) == set(info) | set(suralp_env.stepinfo.SUBSTEP_KEYS)
    for key in suralp_env.stepinfo.SUBSTEP_KEYS:
        assert info_full[key] is suralp_env.substeps(full)[key]
    np.testing.assert_array_equal(
        suralp_env.substeps(lean)["truth"]["corner_forces"], info_full["truth"]["corner_forces"]
    )
    assert len(pickle.dumps(info)) < 1024 < 8 * 1024 < len(pickle.dumps(info_full))
    with pytest.raises(ValueError, match="info_level"):
        make(info_level="all")


def test_step_info_substeps_and_truth():
    env = make(info_level="substeps")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(12))
    n = env.unwrapped.n_substeps
    assert info["sensors"]["accelerometer"].shape == (n, 3)
    assert info["sensors"]["joint_pos"].shape == (n, 12)
    assert info["planned_contact"].shape == (n, 2)
    assert info["truth"]["corner_forces"].shape == (n, 8)
    assert info["truth"]["cop_in_foot"].shape == (n, 4)
    assert info["true_corner_forces"].shape == (8,)
    assert info["true_cop"].shape == (4,)
    # the foot wrench's F_z is the sum of its corners
    fz = info["truth"]["foot_force_in_world"][:, :, 2]
    np.testing.assert_allclose(fz[:, 0], info["truth"]["corner_forces"][:, :4].sum(1), atol=1e-6)
    # CoP equals the force-weighted centroid of the corners
    f = info["true_corner_forces"][:4]
    corners = suralp_env.model.TABLE_I_CORNERS_IN_FOOT
    np.testing.assert_allclose(info["true_cop"][:2], f @ corners / f.sum(), atol=2e-4)


def test_reward_terms_sum_to_reward():
    env = make(push_force_range_n=(100, 200), push_interval_s=(0.05, 0.1))
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, r, term, _, info = env.step(rng.uniform(-0.2, 0.2, 12).astype(np.float32))
        terms = [info[f"reward_{k}"] for k in suralp_env.env.REWARD_TERMS]
        assert sum(terms) == pytest.approx(r)
        assert not term


def test_seeded_reset_is_deterministic():
    kw = dict(
        sensor_noise=suralp_env.SensorNoise.realistic(),
        push_force_range_n=(100, 300),
        friction_range=(0.6, 1.0),
        payload_mass_range_kg=(0, 10),
    )

    def run(seed):
        env = make(**kw)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            obs, *_ = env.step(np.zeros(12))
            out.append(obs)
        return np.array(out)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_bad_actions():
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(12,\)"):
        env.step(np.zeros(11))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(12, np.nan))
    # out-of-range is clipped: 5 acts like 1
    e1, e2 = make().unwrapped, make().unwrapped
    e1.reset(seed=0)
    e2.reset(seed=0)
    o1, *_ = e1.step(np.full(12, 5.0))
    o2, *_ = e2.step(np.ones(12))
    np.testing.assert_array_equal(o1, o2)


def test_bad_kwargs():
    with pytest.raises(ValueError, match="action_mode"):
        make(action_mode="torque")
    with pytest.raises(ValueError, match="push_force_range_n"):
        make(push_force_range_n=(300, 100))


def test_absolute_mode_and_fall_terminates():
    env = make(action_mode="absolute")
    env.reset(seed=0)
    terminated = False
    for _ in range(300):
        _, _, terminated, _, info = env.step(np.ones(12, dtype=np.float32))
        if terminated:
            break
    assert terminated and info["fell"]


def test_divergence_ends_episode_without_raising():
    env = make()
    env.reset(seed=0)
    env.unwrapped.data.qvel[:] = 1e12  # blow the simulation up
    _, r, terminated, _, info = env.step(np.zeros(12))
    assert terminated and info["diverged"] and r == 0.0


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    check_env(make().unwrapped, skip_render_check=True)


@pytest.mark.slow
def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(make(), warn=True)


def test_render_rgb_array():
    env = make(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.std() > 1.0
    env.close()


def test_effort_reading_models_motor_current():
    from suralp_env import EffortModel

    ideal = make(effort_model=EffortModel(), info_level="substeps")
    ideal.reset(seed=0)
    _, _, _, _, info = ideal.step(np.zeros(12, dtype=np.float32))
    np.testing.assert_array_equal(info["sensors"]["joint_effort"], info["truth"]["joint_effort"])

    env = make(observe_joint_effort=True, info_level="substeps")  # EffortModel.realistic()
    env.reset(seed=0)
    errs = []
    for _ in range(50):
        obs, _, _, _, info = env.step(np.zeros(12, dtype=np.float32))
        tau, qd = info["truth"]["joint_effort"], info["sensors"]["joint_vel"]
        reading = info["sensors"]["joint_effort"]
        gain = env.unwrapped.effort_sensor.gain
        model = gain * (tau + 2.0 * np.tanh(qd / 0.01) + 0.5 * qd)
        errs.append(reading - model)
    resid = np.concatenate(errs)
    # what is left is the 1 N m white noise and the 0.05 N m quantum
    assert resid.std() == pytest.approx(1.0, rel=0.1)
    assert abs(resid.mean()) < 0.05
    sl = env.unwrapped.observation_structure["joint_effort"]
    np.testing.assert_allclose(obs[sl], reading[-1], rtol=1e-6, atol=1e-3)
    assert env.observation_space.shape == (58,)


def test_scheduled_pushes_enter_the_truth():
    env = make(info_level="substeps")
    env.reset(seed=0)
    env.unwrapped.schedule_pushes([(0.05, (0.0, 120.0, 0.0), 0.03)])
    pushes = []
    for _ in range(12):
        _, _, _, _, info = env.step(np.zeros(12, dtype=np.float32))
        pushes.append(info["truth"]["push_force"])
    p = np.concatenate(pushes)
    assert np.count_nonzero(p[:, 1]) == 30 and p[:, 1].max() == 120.0
    assert np.flatnonzero(p[:, 1])[0] == 50  # starts at t = 0.05 s
    with pytest.raises(ValueError, match="finite"):
        env.unwrapped.schedule_pushes([(0.0, (np.nan, 0, 0), 0.1)])


def _fall(env) -> None:
    """Step ``env`` with full absolute actions until it terminates (a fall)."""
    for _ in range(300):
        *_, terminated, _, info = env.step(np.ones(env.action_space.shape, dtype=np.float32))
        if terminated:
            return info
    raise AssertionError("no fall")


def test_stepping_after_termination_needs_a_reset():
    env = make(action_mode="absolute")  # TimeLimit, OrderEnforcing, PassiveEnvChecker
    env.reset(seed=0)
    assert _fall(env)["fell"]
    for _ in range(2):  # until reset, every step raises
        with pytest.raises(gym.error.ResetNeeded, match="reset"):
            env.step(np.zeros(12, dtype=np.float32))
    env.reset(seed=1)
    _, _, terminated, _, _ = env.step(np.zeros(12, dtype=np.float32))
    assert not terminated
    raw = suralp_env.SuralpWalkEnv()  # the bare env: before its first reset too
    with pytest.raises(gym.error.ResetNeeded):
        raw.step(np.zeros(12))
    raw.reset(seed=0)
    raw.data.qvel[:] = 1e12  # diverged: terminated as well
    assert raw.step(np.zeros(12))[2]
    with pytest.raises(gym.error.ResetNeeded):
        raw.step(np.zeros(12))


def test_training_task_and_monitor_reset_after_a_fall():
    """SB3's Monitor and the training task: terminated -> reset -> stepping again works."""
    from stable_baselines3.common.monitor import Monitor

    from training.actions import FootstepAnkleTask

    task = FootstepAnkleTask(
        make(action_mode="residual", action_scale_rad=0.5, info_level="substeps")
    )
    env = Monitor(task)
    env.reset(seed=0)
    for rep in range(2):
        done = False
        for _ in range(400):
            *_, terminated, truncated, _ = env.step(np.ones(4, dtype=np.float32))
            if terminated or truncated:
                done = terminated
                break
        assert done
        with pytest.raises(RuntimeError, match="reset"):  # Monitor's own check
            env.step(np.zeros(4, dtype=np.float32))
        if rep == 0:  # the task underneath raises the env's ResetNeeded
            with pytest.raises(gym.error.ResetNeeded):
                task.step(np.zeros(4, dtype=np.float32))
        env.reset()


def test_constant_imu_bias_fixed_and_drawn_per_episode():
    from suralp_env import SensorNoise

    def reading(noise, seed):
        env = make(sensor_noise=noise)
        obs, _ = env.reset(seed=seed)
        s = env.unwrapped.observation_structure
        return np.concatenate([obs[s["accelerometer"]], obs[s["gyro"]]]).astype(float)

    ideal = reading(SensorNoise(), 0)
    fixed = SensorNoise(accel_bias_mps2=(0.1, -0.2, 0.3), gyro_bias_radps=(0.01, 0.0, -0.02))
    np.testing.assert_allclose(reading(fixed, 0) - ideal, [0.1, -0.2, 0.3, 0.01, 0, -0.02],
                               atol=1e-6)  # fmt: skip
    drawn = SensorNoise(accel_bias_std=0.05, gyro_bias_std=0.004)
    env = make(sensor_noise=drawn)
    biases = []
    for seed in range(60):
        env.reset(seed=seed)
        first = env.unwrapped.sensor_model.accel_const_bias.copy()
        _, _, _, _, info = env.step(np.zeros(12, dtype=np.float32))
        np.testing.assert_array_equal(env.unwrapped.sensor_model.accel_const_bias, first)
        biases.append(np.concatenate([first, env.unwrapped.sensor_model.gyro_const_bias]))
    b = np.array(biases)
    assert b[:, :3].std() == pytest.approx(0.05, rel=0.2)
    assert b[:, 3:].std() == pytest.approx(0.004, rel=0.2)
    np.testing.assert_array_equal(reading(drawn, 7), reading(drawn, 7))  # the seed fixes it
    assert not np.allclose(reading(drawn, 7), reading(drawn, 8))
    with pytest.raises(ValueError, match="accel_bias_mps2"):
        SensorNoise(accel_bias_mps2=(0.0, np.nan, 0.0))
    assert SensorNoise().is_ideal and not fixed.is_ideal
