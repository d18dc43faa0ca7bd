"""Saved policies: a `training.train` run folder loaded as an observation -> action callable.

`load_run` reads a run folder (``best_model.zip`` or ``model.zip``, its
`VecNormalize` statistics and ``config.yml``) into a `LoadedRun`, whose
`LoadedRun.policy` acts deterministically on raw task observations. `zero_policy`
is the scripted walker alone, the baseline every policy is compared with.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from training.config import TrainConfig, load_saved_config

Policy = Callable[[np.ndarray], np.ndarray]
"""Observation (the task's, raw: shape ``(obs_dim,)``) -> action (shape ``(4,)``, in [-1, 1])."""


@dataclass
class LoadedRun:
    """A run folder's policy with what is needed to act: config, condition, normaliser."""

    run_dir: Path
    config: TrainConfig
    feedback: str
    seed: int
    model: Any
    obs_normalizer: Any | None

    def policy(self) -> Policy:
        """Deterministic obs -> action callable (raw observation in, 4-dim action out)."""
        norm = self.obs_normalizer

        def act(obs: np.ndarray) -> np.ndarray:
            o = norm.normalize_obs(obs) if norm is not None else obs
            return self.model.predict(o, deterministic=True)[0]

        return act


def load_run(run_dir: str | Path, which: str = "best") -> LoadedRun:
    """Load ``best_model.zip`` (``which="best"``) or ``model.zip`` (``"final"``) of a run.

    Raises:
        FileNotFoundError: the run folder lacks the model or its config.
        ValueError: ``which`` is neither "best" nor "final".
    """
    from stable_baselines3 import PPO, SAC

    if which not in ("best", "final"):
        raise ValueError(f"which must be 'best' or 'final', got {which!r}")
    run = Path(run_dir)
    model_path = run / ("best_model.zip" if which == "best" else "model.zip")
    norm_path = run / ("best_vecnormalize.pkl" if which == "best" else "vecnormalize.pkl")
    for p in (model_path, run / "config.yml"):
        if not p.exists():
            raise FileNotFoundError(f"{p} not found: is {run} a finished training run?")
    cfg, meta = load_saved_config(run / "config.yml")
    cls = {"ppo": PPO, "sac": SAC}[cfg.algo]
    model = cls.load(str(model_path), device="cpu")
    norm = None
    if norm_path.exists():
        with open(norm_path, "rb") as f:
            norm = pickle.load(f)
        norm.training = False
    return LoadedRun(run, cfg, str(meta["feedback"]), int(meta["seed"]), model, norm)


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """The scripted walker alone: zero footstep and ankle action."""
    return np.zeros(4, dtype=np.float32)
