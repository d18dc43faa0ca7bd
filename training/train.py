"""Train one policy: `train` (the command line is `training.tools.train`).

A run folder receives:

| file | content |
|---|---|
| ``model.zip``, ``vecnormalize.pkl`` | the final policy and its `VecNormalize` statistics |
| ``best_model.zip``, ``best_vecnormalize.pkl`` | the checkpoint of the best selection evaluation |
| ``evaluations.npz`` | every selection evaluation: timesteps, returns, lengths, falls |
| ``config.yml`` | the resolved config (with ``feedback`` and ``seed``) |
| ``command.txt`` | the command line that made the run |
| ``tb/`` | TensorBoard logs; ``monitor/`` the training episodes (Monitor CSV) |
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from training.config import ALGOS, FEEDBACKS, ConfigError, TrainConfig, save_config
from training.envs import env_factory, make_vec_env

RUN_FILES = (
    "model.zip",
    "vecnormalize.pkl",
    "best_model.zip",
    "best_vecnormalize.pkl",
    "evaluations.npz",
    "config.yml",
    "command.txt",
)
"""Files every finished run folder holds (besides the ``tb/`` and ``monitor/`` folders)."""


def planned_timesteps(cfg: TrainConfig) -> int:
    """Env steps `train` takes for ``cfg.n_timesteps``: SB3 stops at the end of a rollout.

    PPO collects whole rollouts of ``n_steps * n_envs`` steps, SAC steps all envs at
    once, so the budget is rounded up to a multiple of that (what the progress bar
    counts to).
    """
    chunk = cfg.n_envs * (cfg.hyperparams.n_steps if cfg.algo == "ppo" else 1)
    return math.ceil(cfg.n_timesteps / chunk) * chunk


def _progress_bar(total: int):
    """A tqdm bar of env steps that ends at ``total`` (SB3's counts to the budget instead)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class StepBar(BaseCallback):
        def _on_training_start(self) -> None:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, unit="step", desc="training", dynamic_ncols=True)
            self._seen = self.model.num_timesteps

        def _on_step(self) -> bool:
            now = self.model.num_timesteps
            self.bar.update(now - self._seen)
            self._seen = now
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return StepBar()


def _callbacks(eval_env, cfg: TrainConfig, run_dir: Path):
    """The selection `EvalCallback` (re-seeded before every evaluation, logs falls)."""
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class SaveVecNormalize(BaseCallback):
        """Saves the training `VecNormalize` statistics beside a new best model."""

        def __init__(self, path: Path) -> None:
            super().__init__()
            self.path = path

        def _on_step(self) -> bool:
            norm = self.model.get_vec_normalize_env()
            if norm is not None:
                norm.save(str(self.path))
            return True

    class SeededEvalCallback(EvalCallback):
        """`EvalCallback` on the same seeded episodes every time, plus a final evaluation."""

        def __init__(self, *args, selection_seed: int, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.selection_seed = selection_seed
            self.evaluations_falls: list[list[bool]] = []
            self._falls: list[bool] = []
            self._last_eval_call = -1

        def _log_success_callback(self, locals_, globals_) -> None:
            super()._log_success_callback(locals_, globals_)
            if locals_["done"]:
                info = locals_["info"]
                self._falls.append(bool(info.get("fell")) or bool(info.get("diverged")))

        def _on_step(self) -> bool:
            due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if due:
                self.eval_env.seed(self.selection_seed)
                self._falls = []
            out = super()._on_step()
            if due:
                self._last_eval_call = self.n_calls
                self.evaluations_falls.append(self._falls[: self.n_eval_episodes])
                self.logger.record("eval/fall_rate", float(np.mean(self._falls)))
                if self.log_path is not None:
                    np.savez(
                        self.log_path,
                        timesteps=self.evaluations_timesteps,
                        results=self.evaluations_results,
                        ep_lengths=self.evaluations_length,
                        falls=np.array(self.evaluations_falls, dtype=bool),
                    )
            return out

        def _on_training_end(self) -> None:
            if self._last_eval_call != self.n_calls and self.n_calls > 0:
                freq, self.eval_freq = self.eval_freq, self.n_calls
                self._on_step()
                self.eval_freq = freq

    return SeededEvalCallback(
        eval_env,
        selection_seed=cfg.eval.seed,
        n_eval_episodes=cfg.eval.episodes,
        eval_freq=max(cfg.eval.freq // cfg.n_envs, 1),
        best_model_save_path=str(run_dir),
        log_path=str(run_dir),
        deterministic=True,
        callback_on_new_best=SaveVecNormalize(run_dir / "best_vecnormalize.pkl"),
        verbose=0,
    )


def ppo_hyperparams(h) -> dict:
    """The PPO keyword arguments of a config's ``hyperparams`` (learning rate to grad norm)."""
    return {
        "learning_rate": h.learning_rate,
        "n_steps": h.n_steps,
        "batch_size": h.batch_size,
        "n_epochs": h.n_epochs,
        "gamma": h.gamma,
        "gae_lambda": h.gae_lambda,
        "clip_range": h.clip_range,
        "ent_coef": h.ent_coef,
        "vf_coef": h.vf_coef,
        "max_grad_norm": h.max_grad_norm,
        "target_kl": h.target_kl,
    }


def sac_hyperparams(h) -> dict:
    """The SAC keyword arguments of a config's ``hyperparams`` (learning rate to entropy)."""
    return {
        "learning_rate": h.learning_rate,
        "buffer_size": h.buffer_size,
        "batch_size": h.batch_size,
        "learning_starts": h.learning_starts,
        "tau": h.tau,
        "gamma": h.gamma,
        "train_freq": h.train_freq,
        "gradient_steps": h.gradient_steps,
        "ent_coef": h.ent_coef,
        "target_entropy": "auto" if h.target_entropy is None else h.target_entropy,
    }


def build_model(cfg: TrainConfig, venv, seed: int, tensorboard_log: str | None):
    """A stable-baselines3 PPO or SAC model of the config on ``venv``."""
    from stable_baselines3 import PPO, SAC

    h = cfg.hyperparams
    if cfg.algo == "ppo":
        if h.actor_warmup_steps:
            raise ConfigError(
                "hyperparams.actor_warmup_steps is a residual-trainer option "
                "(python -m training.tools.rl_run); this trainer has none"
            )
        return PPO(
            "MlpPolicy",
            venv,
            **ppo_hyperparams(h),
            policy_kwargs={
                "net_arch": {"pi": list(h.net_arch), "vf": list(h.net_arch)},
                "log_std_init": h.log_std_init,
            },
            seed=seed,
            device="cpu",
            tensorboard_log=tensorboard_log,
            verbose=0,
        )
    if cfg.algo == "sac":
        extras = (h.actor_warmup_steps, h.actor_learning_rate, h.residual_anchor)
        if any(extras) or h.fixed_exploration:
            raise ConfigError(
                "hyperparams.actor_warmup_steps, actor_learning_rate, residual_anchor and "
                "fixed_exploration are residual-trainer options (python -m "
                "training.tools.rl_run); this trainer has none"
            )
        return SAC(
            "MlpPolicy",
            venv,
            **sac_hyperparams(h),
            policy_kwargs={"net_arch": list(h.net_arch), "log_std_init": h.log_std_init},
            seed=seed,
            device="cpu",
            tensorboard_log=tensorboard_log,
            verbose=0,
        )
    raise ValueError(f"algo must be one of {ALGOS}, got {cfg.algo!r}")


def make_normalized_venv(cfg: TrainConfig, feedback: str, seed: int, monitor_dir: str | None):
    """The training vec env (`make_vec_env` of the config) inside `VecNormalize`."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_vec_env(
        feedback, cfg.task, cfg.n_envs, 1000 * seed, cfg.vec_env, monitor_dir=monitor_dir
    )
    return VecNormalize(
        venv,
        norm_obs=cfg.normalize.obs,
        norm_reward=cfg.normalize.reward,
        clip_obs=cfg.normalize.clip_obs,
        gamma=cfg.hyperparams.gamma,
    )


def train(
    cfg: TrainConfig,
    feedback: str,
    seed: int,
    run_dir: str | Path,
    *,
    command: str | None = None,
    progress_bar: bool = True,
) -> Path:
    """Train one policy; return its run folder (contents: module docstring, `RUN_FILES`).

    ``command`` is written to ``command.txt`` (the tools give theirs; None: a note
    that `train` was called from Python, ``config.yml`` holding the resolved config);
    ``progress_bar`` shows a bar of env steps up to `planned_timesteps`.

    Raises:
        ValueError: unknown feedback condition or negative seed.
    """
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if feedback not in FEEDBACKS:
        raise ValueError(f"feedback must be one of {FEEDBACKS}, got {feedback!r}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    cfg.validate()
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    save_config(cfg, run / "config.yml", feedback=feedback, seed=seed)
    (run / "command.txt").write_text(
        (command or "train() called from Python; the resolved config is config.yml") + "\n",
        encoding="utf-8",
    )
    torch.set_num_threads(cfg.torch_threads)

    (run / "monitor").mkdir(exist_ok=True)
    venv = make_normalized_venv(cfg, feedback, seed, str(run / "monitor"))
    eval_env = VecNormalize(
        DummyVecEnv(
            [env_factory(feedback, cfg.task, pushes_per_episode=cfg.eval.pushes_per_episode)]
        ),
        norm_obs=cfg.normalize.obs,
        norm_reward=False,
        clip_obs=cfg.normalize.clip_obs,
        training=False,
    )
    model = build_model(cfg, venv, seed, str(run / "tb"))
    callback = _callbacks(eval_env, cfg, run)
    if progress_bar:
        callback = [callback, _progress_bar(planned_timesteps(cfg))]
    t0 = time.perf_counter()
    try:
        model.learn(
            total_timesteps=cfg.n_timesteps,
            callback=callback,
            progress_bar=False,
            tb_log_name=f"{cfg.algo}-{feedback}-s{seed}",
        )
        model.save(str(run / "model.zip"))
        venv.save(str(run / "vecnormalize.pkl"))
    finally:
        venv.close()
        eval_env.close()
    wall = time.perf_counter() - t0
    (run / "train_time.txt").write_text(
        f"steps {model.num_timesteps}\nwall_s {wall:.1f}\n"
        f"frames_per_s {model.num_timesteps / wall:.1f}\n",
        encoding="utf-8",
    )
    return run
