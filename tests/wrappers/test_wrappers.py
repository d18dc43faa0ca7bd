"""Force-observation wrappers: layout, truth, sensor model, faults, vector envs."""

import gymnasium as gym
import numpy as np
import pytest

import wrappers
from suralp_env.model import TABLE_I_CORNERS_IN_FOOT
from wrappers import ForceSensorModel, SensorFault, cop_from_corner_forces

ZERO = np.zeros(12, dtype=np.float32)


def run(env, steps, seed=0):
    obs, _ = env.reset(seed=seed)
    infos, observations = [], [obs]
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(ZERO)
        infos.append(info)
        observations.append(obs)
        if term or trunc:
            break
    return np.array(observations), infos


def test_cop_from_corner_forces_is_the_force_centroid():
    pts = TABLE_I_CORNERS_IN_FOOT
    f = np.array([100.0, 300.0, 100.0, 300.0, 0, 0, 0, 0])
    cop = cop_from_corner_forces(f, pts)
    assert cop[0] == pytest.approx((100 * -0.110 + 300 * 0.122) / 400)
    assert cop[1] == pytest.approx(0.0)
    assert cop[2:] == pytest.approx([0.0, 0.0])  # unloaded foot
    with pytest.raises(ValueError, match="8 values"):
        cop_from_corner_forces(np.zeros(6), pts)


def test_both_force_conditions_share_one_layout():
    est = gym.make("SuralpWalkEstimatedForces-v0")
    sen = gym.make("SuralpWalkSensedForces-v0")
    base = gym.make("SuralpWalk-v0")
    assert est.observation_space == sen.observation_space
    assert est.observation_space.shape[0] == base.observation_space.shape[0] + 12
    s_est = est.get_wrapper_attr("observation_structure")
    s_sen = sen.get_wrapper_attr("observation_structure")
    assert s_est == s_sen
    assert s_est["corner_forces"] == slice(46, 54) and s_est["cop"] == slice(54, 58)
    withc = gym.make("SuralpWalkSensedForces-v0", include_contact=True)
    assert withc.observation_space.shape == (60,)


def test_ideal_sensors_read_the_truth():
    env = gym.make("SuralpWalkSensedForces-v0", sensor_model=ForceSensorModel())
    obs, infos = run(env, 60)
    sl = env.get_wrapper_attr("observation_structure")["corner_forces"]
    for o, info in zip(obs[1:], infos, strict=True):
        np.testing.assert_allclose(o[sl], info["true_corner_forces"], rtol=1e-6, atol=1e-3)
        # the true CoP is the wrench's: a tilted foot's contact point rolls on its 5 mm
        # sphere, off the Table I point by a fraction of a millimetre
        np.testing.assert_allclose(info["sensed_cop"], info["true_cop"], atol=1e-3)


def test_realistic_sensor_errors_have_the_documented_size():
    model = ForceSensorModel.realistic(lag_s=0.0, bias_range_n=0.0)
    env = gym.make("SuralpWalkSensedForces-v0", sensor_model=model, info_level="substeps")
    _, infos = run(env, 100)
    err = np.concatenate([i["sensed_corner_forces"] - i["truth"]["corner_forces"] for i in infos])
    loaded = np.concatenate([i["truth"]["corner_forces"] for i in infos]) > 20
    assert err[loaded].std() == pytest.approx(2.0, rel=0.15)  # 2 N noise, 0.25 N quantum


def test_injected_faults():
    faults = (
        SensorFault("offset", 0, 0.2, 50.0),
        SensorFault("dropout", 5, 0.2),
        SensorFault("frozen", 6, 0.2),
        SensorFault("drift", 7, 0.2, 100.0),
    )
    env = gym.make(
        "SuralpWalkSensedForces-v0",
        sensor_model=ForceSensorModel(faults=faults),
        info_level="substeps",
    )
    _, infos = run(env, 60)
    late = [i for i in infos if i["time_s"] > 0.3]
    r = np.concatenate([i["sensed_corner_forces"] for i in late])
    t = np.concatenate([i["truth"]["corner_forces"] for i in late])
    times = np.concatenate([i["sensors"]["t_s"] for i in late])
    np.testing.assert_allclose(r[:, 0] - t[:, 0], 50.0, atol=1e-6)
    assert np.all(r[:, 5] == 0.0)
    assert np.ptp(r[:, 6]) == 0.0 and np.ptp(t[:, 6]) > 1.0
    np.testing.assert_allclose(r[:, 7] - t[:, 7], 100.0 * (times - 0.2), atol=1e-6)
    assert late[-1]["sensor_faults_active"].tolist() == [1, 0, 0, 0, 0, 1, 1, 1]


def test_estimated_forces_follow_the_truth_in_a_rollout():
    env = gym.make("SuralpWalkEstimatedForces-v0")
    obs, infos = run(env, 150)
    est = np.array([i["estimated_corner_forces"] for i in infos])
    true = np.array([i["true_corner_forces"] for i in infos])
    # total load per foot: the estimator carries the robot's weight where the truth does
    mg = 114 * 9.81
    settled = slice(20, None)
    total_err = est[settled].sum(1) - true[settled].sum(1)
    assert np.sqrt(np.mean(total_err**2)) < 0.05 * mg
    assert all(i["estimator_failures"] == 0 for i in infos)
    sl = env.get_wrapper_attr("observation_structure")["corner_forces"]
    np.testing.assert_allclose(obs[-1][sl], est[-1], rtol=1e-5, atol=1e-3)


def test_nan_sample_is_counted_not_raised():
    env = gym.make("SuralpWalkEstimatedForces-v0").unwrapped  # the wrapper's inner env
    wrapped = wrappers.EstimatedForceObservation(env)
    wrapped.reset(seed=0)
    original = env._read_sensors

    def glitch(rows):
        raw = original(rows)
        raw["gyro"] = raw["gyro"].copy()
        raw["gyro"][3] = np.nan
        return raw

    env._read_sensors = glitch
    obs, _, _, _, info = wrapped.step(ZERO)
    assert info["estimator_failures"] == 1 and "gyro" in info["estimator_reason"]
    assert np.isfinite(obs).all()


def test_seeded_wrapped_envs_repeat():
    for eid in ("SuralpWalkEstimatedForces-v0", "SuralpWalkSensedForces-v0"):
        a, _ = run(gym.make(eid), 30, seed=5)
        b, _ = run(gym.make(eid), 30, seed=5)
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("eid", ["SuralpWalkEstimatedForces-v0", "SuralpWalkSensedForces-v0"])
def test_checkers(eid):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    gym_check(gym.make(eid), skip_render_check=True)
    sb3_check(gym.make(eid))


def test_vector_envs():
    from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv

    fns = [lambda: gym.make("SuralpWalkSensedForces-v0") for _ in range(2)]
    for cls in (SyncVectorEnv, AsyncVectorEnv):
        venv = cls(fns)
        obs, _ = venv.reset(seed=0)
        obs, *_ = venv.step(np.zeros((2, 12), dtype=np.float32))
        assert obs.shape == (2, 58)
        venv.close()


@pytest.mark.slow
def test_sb3_subproc_vecnormalize():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

    # subprocesses start fresh: the "module:" prefix makes them import (and register) it
    venv = VecNormalize(
        make_vec_env("wrappers:SuralpWalkEstimatedForces-v0", n_envs=2, vec_env_cls=SubprocVecEnv)
    )
    venv.reset()
    obs, *_ = venv.step(np.zeros((2, 12), dtype=np.float32))
    assert obs.shape == (2, 58) and np.isfinite(obs).all()
    venv.close()


def test_accuracy_keys_match_an_independent_computation():
    from wrappers import ACCURACY_KEYS

    env = gym.make("SuralpWalkEstimatedForces-v0", max_episode_steps=120, info_level="substeps")
    _, infos = run(env, 200)
    final = infos[-1]
    assert set(ACCURACY_KEYS) <= set(final)
    est = np.concatenate([i["estimated_corner_forces_substeps"] for i in infos])
    true = np.concatenate([i["truth"]["corner_forces"] for i in infos])
    assert final["est_corner_rmse_n"] == pytest.approx(np.sqrt(np.mean((est - true) ** 2)))
    fz = est[:, :4].sum(1) - true[:, :4].sum(1)
    assert final["est_fz_rmse_right_n"] == pytest.approx(np.sqrt(np.mean(fz**2)))
    assert final["est_samples"] == 1200 and final["est_failure_share"] == 0.0
    assert 0 < final["est_cop_rmse_ss_mm"] < 100


def _pushed_run(force_n, duration_s, steps):
    env = gym.make("SuralpWalkEstimatedForces-v0", max_episode_steps=steps, info_level="substeps")
    env.reset(seed=0)
    env.unwrapped.schedule_pushes([(0.5, np.array([force_n, 0.0, 0.0]), duration_s)])
    infos = []
    for _ in range(steps):
        *_, term, trunc, info = env.step(ZERO)
        infos.append(info)
        if term or trunc:
            break
    env.close()
    est = np.concatenate([i["estimated_corner_forces_substeps"] for i in infos])
    true = np.concatenate([i["truth"]["corner_forces"] for i in infos])
    pushed = np.concatenate([np.any(i["truth"]["push_force"] != 0, axis=1) for i in infos])
    return infos, est, true, pushed


def _quiet_rmse(est, true, keep):
    return np.sqrt(np.mean((est[keep] - true[keep]) ** 2))


def test_quiet_accuracy_leaves_out_the_push_and_what_follows():
    infos, est, true, pushed = _pushed_run(400.0, 0.1, 120)
    final = infos[-1]
    assert not final["fell"] and pushed.sum() == 100  # 0.1 s of 1 kHz samples
    first, last = np.flatnonzero(pushed)[[0, -1]]
    keep = np.ones(len(pushed), dtype=bool)
    keep[first : last + 201] = False  # the push and the 0.2 s after it
    assert final["est_corner_rmse_quiet_n"] == pytest.approx(_quiet_rmse(est, true, keep))
    assert final["est_quiet_share"] == pytest.approx(keep.mean())
    # an unmodelled 400 N on the trunk: the pushed samples are the worst ones
    assert final["est_corner_rmse_quiet_n"] < final["est_corner_rmse_n"]


def test_quiet_accuracy_leaves_out_the_fall():
    infos, est, true, pushed = _pushed_run(1500.0, 0.3, 400)
    final = infos[-1]
    assert final["fell"]
    first, last = np.flatnonzero(pushed)[[0, -1]]
    keep = np.ones(len(pushed), dtype=bool)
    keep[first : last + 201] = False
    keep[-500:] = False  # the last 0.5 s before the fall ended the episode
    assert final["est_corner_rmse_quiet_n"] == pytest.approx(_quiet_rmse(est, true, keep))
    # before the last step, the running figure still counts the recent samples
    assert infos[-2]["est_quiet_share"] > final["est_quiet_share"]


def test_monitor_logs_accuracy(tmp_path):
    from stable_baselines3.common.monitor import Monitor

    from wrappers import ACCURACY_KEYS

    env = Monitor(
        gym.make("SuralpWalkEstimatedForces-v0", max_episode_steps=30),
        str(tmp_path / "m"),
        info_keywords=ACCURACY_KEYS,
    )
    run(env, 40)
    env.close()
    text = (tmp_path / "m.monitor.csv").read_text().splitlines()
    assert "est_corner_rmse_n" in text[1] and len(text) == 3


def test_sensor_and_monitor_params_take_arrays_and_lists():
    from wrappers import FaultMonitorConfig

    faults = [SensorFault("offset", 0, 0.2, 50.0)]  # a list, not a tuple
    model = ForceSensorModel(faults=faults, random_fault_magnitudes=np.array([60.0, 30.0]))
    assert model == ForceSensorModel(faults=tuple(faults), random_fault_magnitudes=(60.0, 30.0))
    env = gym.make("SuralpWalkSensedForces-v0", sensor_model=model)
    _, infos = run(env, 30)
    assert infos[-1]["sensor_faults_active"][0]  # the listed fault is in force
    cfg = FaultMonitorConfig(residual_std=np.array([10.0, 3.0, 4.0]))
    assert cfg == FaultMonitorConfig() and hash(cfg) == hash(FaultMonitorConfig())
    with pytest.raises(ValueError, match=r"random_fault_magnitudes must be of shape \(2,\)"):
        ForceSensorModel(random_fault_magnitudes=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"residual_std must be of shape \(3,\)"):
        FaultMonitorConfig(residual_std=(1.0, 2.0))
    with pytest.raises(TypeError, match="faults must be SensorFault"):
        ForceSensorModel(faults=[("offset", 0, 0.2, 50.0)])
