"""Checkpoints of a residual run (`training.rl_train`): everything a continued run needs.

One file, written atomically, for either learner:

- both: the policy (for SAC: actor, twin critics and their targets) and its
  optimizers, the `VecNormalize` statistics with its running returns (which SB3's
  own `VecNormalize.save` drops), the training envs pickled mid-episode (MuJoCo
  state, wrappers, the attitude filter, every named random stream), the
  algorithm's counters and last observations, the episode-info buffers, and the
  torch, numpy (legacy global: SB3 shuffles minibatches and samples its replay
  buffer with it) and Python RNG states;
- SAC also: the replay buffer (its arrays, position and fill flag) and the
  entropy coefficient with its optimizer.

Restored in that order, with the RNG states last, a run continues bit-identically
(`tests/training/test_residual.py`). `load_model` and `load_policy` read a finished
run's final model. `extend_finished_run` turns a finished run into an unfinished
longer one (`training.rl_train.run` with more steps).
"""

from __future__ import annotations

import os
import pickle
import random
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from training.config import TrainConfig, save_config

FORMAT = 2
"""1: PPO only (the pilot and design 2); 2: adds ``algo`` and SAC's state."""


def _rng_state() -> dict[str, Any]:
    import torch

    legacy = np.random.get_state()  # noqa: NPY002
    return {"torch": torch.get_rng_state(), "numpy": legacy, "python": random.getstate()}


def _set_rng_state(state: dict[str, Any]) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])


def _algo(model) -> str:
    from stable_baselines3 import SAC

    return "sac" if isinstance(model, SAC) else "ppo"


def save_checkpoint(path: Path, model, log: dict, wall_s: float, cpu_s: float = 0.0) -> None:
    """Everything a continued run needs (module docstring), written atomically."""
    import torch

    norm = model.get_env()
    algo = _algo(model)
    doc = {
        "format": FORMAT,
        "algo": algo,
        "num_timesteps": model.num_timesteps,
        "n_updates": model._n_updates,
        "episode_num": model._episode_num,
        "policy": model.policy.state_dict(),
        "last_obs": model._last_obs,
        "last_episode_starts": model._last_episode_starts,
        "last_original_obs": model._last_original_obs,
        "ep_info_buffer": list(model.ep_info_buffer),
        "ep_success_buffer": list(model.ep_success_buffer),
        "venv": pickle.dumps(norm.venv),
        "norm_state": norm.__getstate__(),
        "norm_returns": norm.returns.copy(),
        "rng": _rng_state(),
        "log": log,
        "wall_s": wall_s,
        "cpu_s": cpu_s,
    }
    if algo == "ppo":
        doc["optimizer"] = model.policy.optimizer.state_dict()
    else:
        doc["optimizer"] = {
            "actor": model.actor.optimizer.state_dict(),
            "critic": model.critic.optimizer.state_dict(),
        }
        if model.ent_coef_optimizer is not None:
            doc["log_ent_coef"] = model.log_ent_coef.detach().clone()
            doc["optimizer"]["ent_coef"] = model.ent_coef_optimizer.state_dict()
        doc["replay_buffer"] = pickle.dumps(model.replay_buffer, protocol=5)
    tmp = path.with_suffix(".tmp")
    torch.save(doc, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path, build_model, cfg, seed: int):
    """(model, log, wall_s, cpu_s) restored from a checkpoint; RNG states restored last.

    Args:
        build_model: ``build_model(cfg, venv, seed)`` of `training.rl_train`.

    Raises:
        ValueError: a checkpoint of another learner than ``cfg.algo``.
    """
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    doc = torch.load(path, weights_only=False)
    algo = doc.get("algo", "ppo")
    if algo != cfg.algo:
        raise ValueError(f"{path} is a {algo} checkpoint, the config trains {cfg.algo}")
    dummy = pickle.loads(doc["venv"])
    norm = VecNormalize.__new__(VecNormalize)
    norm.__setstate__(doc["norm_state"])
    norm.set_venv(dummy)
    norm.returns = doc["norm_returns"]
    model = build_model(cfg, norm, seed)
    dummy._reset_seeds()  # the constructor set seeds for a reset that never comes
    model.policy.load_state_dict(doc["policy"])
    if algo == "ppo":
        model.policy.optimizer.load_state_dict(doc["optimizer"])
    else:
        model.actor.optimizer.load_state_dict(doc["optimizer"]["actor"])
        model.critic.optimizer.load_state_dict(doc["optimizer"]["critic"])
        if model.ent_coef_optimizer is not None:
            with torch.no_grad():
                model.log_ent_coef.copy_(doc["log_ent_coef"])
            model.ent_coef_optimizer.load_state_dict(doc["optimizer"]["ent_coef"])
        model.replay_buffer = pickle.loads(doc["replay_buffer"])
    model.num_timesteps = doc["num_timesteps"]
    model._n_updates = doc["n_updates"]
    model._episode_num = doc["episode_num"]
    model._last_obs = doc["last_obs"]
    model._last_episode_starts = doc["last_episode_starts"]
    model._last_original_obs = doc["last_original_obs"]
    model.ep_info_buffer = deque(doc["ep_info_buffer"], maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(doc["ep_success_buffer"], maxlen=model._stats_window_size)
    _set_rng_state(doc["rng"])
    return model, doc["log"], float(doc["wall_s"]), float(doc.get("cpu_s", 0.0))


def load_model(path: str | Path, algo: str):
    """A finished run's ``model.zip`` (PPO or `ResidualSAC`), on the CPU."""
    if algo == "sac":
        from training.asymmetric_sac import ResidualSAC

        return ResidualSAC.load(path, device="cpu")
    from stable_baselines3 import PPO

    return PPO.load(path, device="cpu")


def load_policy(run_dir: str | Path):
    """(controller factory, run config, run extras) of a finished run folder: the final
    model; ``factory(task_env)`` is its deterministic policy as a controller."""
    import pickle

    from training.config import load_saved_config
    from training.residual import PolicyController

    d = Path(run_dir)
    cfg, extra = load_saved_config(d / "config.yml")
    model = load_model(d / "model.zip", cfg.algo)
    with open(d / "vecnormalize.pkl", "rb") as f:
        norm = pickle.load(f)
    gains = {k: v for k, v in extra["base_params"].items() if k != "attitude_kp"}

    def factory(env):
        return PolicyController(
            env, model.policy, gains, extra["residual_scale"], normalize=norm.normalize_obs
        )

    return factory, cfg, extra


def extend_finished_run(
    run_dir: Path, steps: int, cfg: TrainConfig, meta: dict, extra: dict, commit: str
) -> None:
    """Turn a run finished at ``steps`` into an unfinished one of ``cfg.n_timesteps``:
    its final checkpoint is where training continues (a run's updates depend on the
    step count, not on the total it aims at: tested), its shorter end is kept as
    ``done-<steps>.json``, ``model-<steps>.zip``, ``vecnormalize-<steps>.pkl``, and the
    config, rewritten last, records every length it was extended from (a kill half-way
    leaves a folder the next call extends again)."""
    for name in ("done.json", "model.zip", "vecnormalize.pkl"):
        if (run_dir / name).exists():
            stem, _, ext = name.partition(".")
            (run_dir / name).rename(run_dir / f"{stem}-{steps}.{ext}")
    history = [*extra.get("extended_from", []), {"steps": steps, "commit": extra.get("commit")}]
    save_config(cfg, run_dir / "config.yml", **meta, commit=commit, extended_from=history)
