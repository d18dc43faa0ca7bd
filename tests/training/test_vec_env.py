"""Training's vectorisation: picked by measurement, step-level info across the process
boundary, and the shared-memory vec env learning exactly what DummyVecEnv does."""

from __future__ import annotations

import numpy as np
import pytest

from training.config import TaskConfig, load_config
from training.envs import AUTO_CANDIDATES, make_vec_env, pick_vec_env
from training.grid import ray_cpus


def test_auto_vectorisation_measures_both_and_keeps_the_faster():
    kind, rates = pick_vec_env("none", TaskConfig(), 2, steps=10)
    assert set(rates) == set(AUTO_CANDIDATES) and min(rates.values()) > 0
    assert kind == max(rates, key=rates.get)
    assert pick_vec_env("none", TaskConfig(), 1) == ("dummy", {})


@pytest.mark.parametrize("kind", ["subproc", pytest.param("shm", marks=pytest.mark.slow)])
def test_training_envs_send_step_level_info_only(kind):
    """The task reads the 1 kHz arrays inside the worker; none of them is pickled back."""
    venv = make_vec_env("none", TaskConfig(), 2, seed=3, vec_env=kind)
    try:
        venv.reset()
        zero = np.zeros((2, *venv.action_space.shape), dtype=venv.action_space.dtype)
        *_, infos = venv.step(zero)
        for info in infos:
            assert {"sensors", "truth", "planned_contact"}.isdisjoint(info)
            assert "reward_com" in info and "fell" in info
    finally:
        venv.close()


def test_config_accepts_the_new_kinds_and_ray_reserves_their_cpus():
    for kind in ("shm", "auto"):
        cfg = load_config("ppo", [f"vec_env={kind}", "n_envs=2"])
        assert cfg.vec_env == kind and ray_cpus(cfg) == 2
    assert ray_cpus(load_config("ppo", ["vec_env=dummy", "n_envs=2"])) == 1


@pytest.mark.slow
def test_ppo_learns_the_same_with_shared_memory_as_with_dummy():
    """PPO (VecNormalize on top, 2 envs, 3 updates through episode ends) gives bit-identical
    weights and normalisation statistics with vec_env=shm and vec_env=dummy."""
    import torch

    from training.train import build_model, make_normalized_venv

    out = {}
    for kind in ("dummy", "shm"):
        cfg = load_config(
            "ppo",
            [f"vec_env={kind}", "n_envs=2", "hyperparams.n_steps=64", "hyperparams.batch_size=64",
             "task.max_episode_steps=40"],
        )  # fmt: skip
        torch.set_num_threads(cfg.torch_threads)
        venv = make_normalized_venv(cfg, "none", seed=0, monitor_dir=None)
        try:
            model = build_model(cfg, venv, seed=0, tensorboard_log=None)
            model.learn(total_timesteps=384)
            out[kind] = (
                {k: v.clone() for k, v in model.policy.state_dict().items()},
                venv.obs_rms.mean.copy(),
                venv.ret_rms.var.copy(),
                model.ep_info_buffer.copy(),
            )
        finally:
            venv.close()
    (wa, ma, ra, ea), (wb, mb, rb, eb) = out["dummy"], out["shm"]
    assert len(ea) >= 2  # episodes ended (time limit 40 steps) inside the run
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    assert ma.tobytes() == mb.tobytes() and ra.tobytes() == rb.tobytes()
    assert [e["r"] for e in ea] == [e["r"] for e in eb]
