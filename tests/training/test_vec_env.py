"""Training's vectorisation: picked by measurement, step-level info across the pipe."""

from __future__ import annotations

import numpy as np

from training.config import TaskConfig
from training.envs import make_vec_env, pick_vec_env


def test_auto_vectorisation_measures_both_and_keeps_the_faster():
    kind, rates = pick_vec_env("none", TaskConfig(), 2, steps=10)
    assert set(rates) == {"dummy", "subproc"} and min(rates.values()) > 0
    assert kind == max(rates, key=rates.get)
    assert pick_vec_env("none", TaskConfig(), 1) == ("dummy", {})


def test_training_envs_send_step_level_info_only():
    """The task reads the 1 kHz arrays inside the worker; none of them is pickled back."""
    venv = make_vec_env("none", TaskConfig(), 2, seed=3, vec_env="subproc")
    try:
        venv.reset()
        zero = np.zeros((2, *venv.action_space.shape), dtype=venv.action_space.dtype)
        *_, infos = venv.step(zero)
        for info in infos:
            assert {"sensors", "truth", "planned_contact"}.isdisjoint(info)
            assert "reward_com" in info and "fell" in info
    finally:
        venv.close()
