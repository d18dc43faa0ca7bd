"""Step info by level, the compiled foot-wrench truth, and wrappers inside vector workers."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import suralp_env
import wrappers  # noqa: F401  (registers the force conditions)
from suralp_env import PushDistribution, StepLevelInfo, substeps
from suralp_env.foot_wrench import WRENCH_KEYS, foot_wrench, foot_wrench_reference
from suralp_env.physics import MIN_NORMAL_FORCE_N

PUSHED = dict(pushes=PushDistribution.recovery(window_s=(0.2, 0.3)))


def test_compiled_wrench_is_the_numpy_definition_bit_for_bit():
    """Every wrench key of a pushed walk, and of random rows (unloaded feet, signed zeros),
    identical to the numpy reference: the same operations in the same order."""
    env = gym.make("SuralpWalk-v0", **PUSHED)
    env.reset(seed=4)
    ph = env.unwrapped.physics
    rng = np.random.default_rng(0)
    recorded = []
    original = ph.truth

    def spy(rows, push):
        recorded.append((rows.copy(), push.copy()))
        return original(rows, push)

    ph.truth = spy
    for _ in range(150):
        env.step(rng.uniform(-0.3, 0.3, 12).astype(np.float32))
    random_rows = rng.normal(size=(400, 10, env.unwrapped.model.nsensordata))
    random_rows[:, :, ph.foot_contact.start] = rng.integers(0, 2, (400, 10))  # found flags
    random_rows[:, ::3, ph.foot_contact] = 0.0  # unloaded feet: all-zero contact data
    cases = recorded + [(r, rng.normal(size=(10, 3))) for r in random_rows]
    assert any(np.linalg.norm(p, axis=1).max() > 0 for _, p in recorded)  # a push is in
    for rows, push in cases:
        args = (rows, ph.foot_contact, ph.foot_frames, push, ph.total_mass, ph.gravity)
        fast = foot_wrench(*args, MIN_NORMAL_FORCE_N)
        ref = foot_wrench_reference(*args, MIN_NORMAL_FORCE_N)
        for key, a, b in zip(WRENCH_KEYS, fast, ref, strict=True):
            assert a.dtype == b.dtype and a.shape == b.shape, key
            assert a.tobytes() == b.tobytes(), key  # bits, signed zeros included


def test_estimated_info_is_light_and_its_substeps_stay_in_the_process():
    env = gym.make(wrappers.FEEDBACK_IDS["estimated"], estimator_config="paper")
    env.reset(seed=0)
    sizes = []
    for _ in range(20):
        *_, info = env.step(np.zeros(12, dtype=np.float32))
        sizes.append(len(pickle.dumps(info)))
    assert max(sizes) <= 2048  # the budget; ~12.5 KB at info_level="substeps"
    sub = substeps(env)
    assert sub["estimated_corner_forces_substeps"].shape == (10, 8)
    assert "estimated_corner_forces_substeps" not in info and "truth" not in info


def test_step_level_info_wrapper_drops_what_the_stack_published():
    env = StepLevelInfo(gym.make(wrappers.FEEDBACK_IDS["sensed"], info_level="substeps"))
    env.reset(seed=0)
    *_, info = env.step(np.zeros(12, dtype=np.float32))
    assert {"sensors", "truth", "sensed_corner_forces"} <= set(substeps(env))
    assert not set(substeps(env)) & set(info)
    assert "sensed_cop" in info


@pytest.mark.parametrize("library", ["gymnasium", "sb3"])
def test_substep_wrappers_work_inside_vector_workers(library):
    """The estimator and its accuracy run in each worker on that worker's substeps, at
    the default (step) info level: the same observations and accuracy figures as the
    same env stepped in this process."""
    eid = "wrappers:" + wrappers.FEEDBACK_IDS["estimated"]  # made in spawned workers too
    kw, steps = dict(estimator_config="paper"), 25
    local = [gym.make(eid, **kw) for _ in range(2)]
    obs_local = np.stack([e.reset(seed=10 + i)[0] for i, e in enumerate(local)])
    if library == "gymnasium":
        venv = gym.make_vec(eid, 2, vectorization_mode="async", **kw)
        obs, _ = venv.reset(seed=[10, 11])
    else:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        from suralp_env.tools.vector_bench import make_vector

        venv = make_vector("sb3-subproc", eid, 2, **kw)
        assert isinstance(venv, SubprocVecEnv)
        venv.seed(10)
        obs = venv.reset()
    try:
        np.testing.assert_array_equal(obs, obs_local)
        zero = np.zeros((2, 12), dtype=np.float32)
        for _ in range(steps):
            out = venv.step(zero)
            local_out = [e.step(zero[0]) for e in local]
        np.testing.assert_array_equal(out[0], np.stack([o[0] for o in local_out]))
        infos = out[-1]
        for i, (*_, info) in enumerate(local_out):
            if library == "gymnasium":
                got = infos["est_corner_rmse_n"][i]
            else:
                got = infos[i]["est_corner_rmse_n"]
            assert got == info["est_corner_rmse_n"] and info["est_samples"] == 10 * steps
    finally:
        venv.close()


def test_substeps_record_is_fresh_every_step_and_cleared_at_reset():
    env = gym.make("SuralpWalk-v0")
    env.reset(seed=0)
    env.step(np.zeros(12, dtype=np.float32))
    first = substeps(env)
    env.step(np.zeros(12, dtype=np.float32))
    assert substeps(env) is not first
    assert first["sensors"]["t_s"][0] == 0.0 and substeps(env)["sensors"]["t_s"][0] == 0.01
    env.reset(seed=1)
    assert substeps(env) == {}
    assert suralp_env.INFO_LEVELS == ("step", "substeps")
