"""Train a residual policy on controller (b), resumable at checkpoint level.

A run trains PPO (`training.asymmetric.AsymmetricPolicy`, the presets ``pilot``
and ``survival``) or SAC (`training.asymmetric_sac`, the preset ``sac``) in the
residual task (`training.residual.ResidualTask`) of one feedback condition, in
chunks of ``eval.freq`` env steps (<= 100k; for PPO a whole number of rollouts).
After every chunk it evaluates the deterministic policy on the monitoring episodes
(the feedback experiment's selection seeds, 1000000 onwards) and writes a
checkpoint (`training.rl_checkpoint`: weights, optimizers, normalisation, the
envs mid-episode, SAC's replay buffer, counters, RNG states). A stopped run
started again continues from its last checkpoint and ends bit-identical to a run
never stopped (tested on the ``small`` and ``sac-small`` presets in a fresh
process). A finished run asked for more steps continues from its final
checkpoint and ends where a run of that length from the start would (tested on
``sac-small``: nothing a run does depends on the total it aims at).

Run folder: ``config.yml`` (resolved config, condition, seed, base gains,
commit), ``checkpoint.pt`` (latest), ``curve.json`` (monitoring evaluations and
training episodes), and when done ``model.zip`` + ``vecnormalize.pkl`` (the
final model: no checkpoint selection) and ``done.json`` (steps, wall time,
frames/s).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from training.config import TrainConfig, load_config, save_config
from training.residual import ResidualTask
from training.resume import write_json
from training.rl_checkpoint import extend_finished_run, load_checkpoint, save_checkpoint

CONFIGS = Path(__file__).resolve().parent / "configs"
CONFIG_PATHS = {"ppo": CONFIGS / "residual.yml", "sac": CONFIGS / "residual_sac.yml"}
"""Each learner's residual config file."""
CONFIG_PATH = CONFIG_PATHS["ppo"]
BASE_SUMMARY = Path(__file__).resolve().parents[1] / "docs/results/feedback/summary.json"
MAX_CHECKPOINT_STEPS = 100_000
RESIDUAL_SCALE = 1.0
"""Task action per unit residual: the policy may move a footstep by up to 0.10 m and
the ankles by up to 0.05 rad on top of controller (b)."""

PRESETS: dict[str, list[str]] = {
    "pilot": [],
    # the resume test: a few PPO updates on short episodes with an early push
    "small": [
        "n_timesteps=512",
        "hyperparams.n_steps=64",
        "hyperparams.batch_size=64",
        "hyperparams.n_epochs=2",
        "hyperparams.net_arch=[16,16]",
        "eval.freq=256",
        "eval.episodes=1",
        "task.max_episode_steps=60",
        "task.push_window_s=[0.2,0.4]",
    ],
    # design 2 (after the pilot gate failed): a smaller, KL-limited step, the actor
    # frozen for the first checkpoint chunk while the critic learns (b)'s values, a
    # reward of survival alone and a 10x residual penalty (docs/rl.md)
    "survival": [
        "hyperparams.learning_rate=1e-4",
        "hyperparams.target_kl=0.01",
        "hyperparams.actor_warmup_steps=98304",
        "task.com_weight=0.0",
        "task.upright_weight=0.0",
        "task.action_weight=1.0",
    ],
    # design 3: SAC with the same asymmetric critic (configs/residual_sac.yml)
    "sac": [],
    # design 3b: the same, the actor anchored at (b) (TD3+BC's term, (b) the behaviour)
    "sac-anchor": ["hyperparams.residual_anchor=50.0"],
    # design 3c: the anchor, and exploration fixed at std 0.082 (no entropy term): at
    # the actor's release the learnt std rose from 0.08 to ~0.8 within 4k steps
    "sac-fixed": [
        "hyperparams.residual_anchor=50.0",
        "hyperparams.fixed_exploration=true",
        'hyperparams.ent_coef="0.0"',
    ],
    # design 4: design 3c's learner, the action with the hip strategy (training.hip): the
    # oracle found it rescues every fall of (b) on the gate's walks, 18 of 27 robustly
    "sac-fixed-hip": [
        "hyperparams.residual_anchor=50.0",
        "hyperparams.fixed_exploration=true",
        'hyperparams.ent_coef="0.0"',
        "task.trunk_tilt_scale_rad=0.15",
    ],
    # the SAC resume test: a few hundred gradient steps on short episodes
    "sac-small": [
        "n_timesteps=512",
        "hyperparams.buffer_size=1024",
        "hyperparams.batch_size=32",
        "hyperparams.learning_starts=64",
        "hyperparams.net_arch=[16,16]",
        "hyperparams.actor_warmup_steps=0",
        "eval.freq=256",
        "eval.episodes=1",
        "task.max_episode_steps=60",
        "task.push_window_s=[0.2,0.4]",
    ],
}
PRESET_ALGO = {
    "sac": "sac",
    "sac-anchor": "sac",
    "sac-fixed": "sac",
    "sac-fixed-hip": "sac",
    "sac-small": "sac",
}
"""The learner of each preset (the others: PPO)."""


def base_params(summary: str | Path = BASE_SUMMARY) -> dict[str, float]:
    """Controller (b)'s chosen gains (``attitude_kp``, ``kp``, ``kd_s``) from a
    feedback-experiment ``summary.json``."""
    doc = json.loads(Path(summary).read_text())
    try:
        return {k: float(v) for k, v in doc["arms"]["imu-ankle"]["params"].items()}
    except KeyError as exc:
        raise ValueError(f"{summary} has no arms.imu-ankle.params") from exc


def residual_config(
    preset: str = "pilot", overrides: list[str] | None = None, attitude_kp: float = 0.02
) -> TrainConfig:
    """The residual run's `TrainConfig` (``configs/residual.yml``, a preset, overrides),
    with the base controller's attitude-filter gain; checks the checkpoint interval."""
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    extra = [*PRESETS[preset], *(overrides or []), f"task.attitude_kp={attitude_kp}"]
    algo = PRESET_ALGO.get(preset, "ppo")
    cfg = load_config(algo, extra, path=CONFIG_PATHS[algo])
    # PPO learns in whole rollouts, SAC steps every env at once
    unit = cfg.hyperparams.n_steps * cfg.n_envs if algo == "ppo" else cfg.n_envs
    if cfg.eval.freq % unit or cfg.eval.freq > MAX_CHECKPOINT_STEPS:
        what = "n_steps x n_envs" if algo == "ppo" else "n_envs"
        raise ValueError(
            f"eval.freq (the checkpoint interval) must be a multiple of {what} = "
            f"{unit} and <= {MAX_CHECKPOINT_STEPS}, got {cfg.eval.freq}"
        )
    if cfg.task.gravity_source != "imu":
        raise ValueError("controller (b) needs task.gravity_source=imu")
    return cfg


def train_seed(seed: int) -> int:
    """First training env seed of run seed ``seed`` (env i: +i), apart from the
    selection (1e6) and test (2e6) seeds."""
    return 1000 * seed


# ------------------------------------------------------------------ building
def _env_thunk(feedback: str, cfg: TrainConfig, base: dict[str, float]):
    def thunk():
        from stable_baselines3.common.monitor import Monitor

        import suralp_env
        from training.envs import make_env

        gains = {k: v for k, v in base.items() if k != "attitude_kp"}
        env = ResidualTask(
            make_env(feedback, cfg.task), gains, RESIDUAL_SCALE, cfg.task.action_weight
        )
        # the 1 kHz arrays stay below (the vec env deep-copies every step's info)
        return Monitor(suralp_env.StepLevelInfo(env), None, info_keywords=("fell", "diverged"))

    return thunk


def make_training_venv(feedback: str, cfg: TrainConfig, base: dict[str, float]):
    """``cfg.n_envs`` residual envs in a `DummyVecEnv` inside `VecNormalize`."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    dummy = DummyVecEnv([_env_thunk(feedback, cfg, base) for _ in range(cfg.n_envs)])
    return VecNormalize(
        dummy,
        norm_obs=cfg.normalize.obs,
        norm_reward=cfg.normalize.reward,
        clip_obs=cfg.normalize.clip_obs,
        gamma=cfg.hyperparams.gamma,
    )


def build_model(cfg: TrainConfig, venv, seed: int):
    """PPO (`training.asymmetric`) or SAC (`training.asymmetric_sac`) with the
    asymmetric policy on ``venv`` (weights from ``seed``)."""
    from stable_baselines3 import PPO

    from training.asymmetric import AsymmetricPolicy
    from training.train import ppo_hyperparams

    layout = venv.get_attr("layout")[0]
    h = cfg.hyperparams
    if cfg.algo == "sac":
        return _build_sac(cfg, venv, seed, layout)
    return PPO(
        AsymmetricPolicy,
        venv,
        **ppo_hyperparams(h),
        seed=seed,
        device="cpu",
        verbose=0,
        policy_kwargs=_policy_kwargs(h, layout, seed),
    )


def _policy_kwargs(h, layout, seed: int) -> dict:
    """The asymmetric policies' keyword arguments: sizes, layout, init seed."""
    return {
        "net_arch": list(h.net_arch),
        "log_std_init": h.log_std_init,
        "n_common": layout.n_common,
        "n_force": layout.n_force,
        "n_privileged": layout.n_privileged,
        "init_seed": seed,
    }


def _build_sac(cfg: TrainConfig, venv, seed: int, layout):
    from training.asymmetric_sac import AsymmetricSACPolicy, ResidualSAC
    from training.train import sac_hyperparams

    h = cfg.hyperparams
    return ResidualSAC(
        AsymmetricSACPolicy,
        venv,
        actor_warmup_steps=h.actor_warmup_steps,
        actor_learning_rate=h.actor_learning_rate,
        residual_anchor=h.residual_anchor,
        fixed_exploration=h.fixed_exploration,
        **sac_hyperparams(h),
        seed=seed,
        device="cpu",
        verbose=0,
        policy_kwargs=_policy_kwargs(h, layout, seed),
    )


# ---------------------------------------------------------------- monitoring
def policy_controller(model, task_env, base: dict[str, float]):
    """The model's deterministic policy as a controller of a task env."""
    from training.residual import PolicyController

    gains = {k: v for k, v in base.items() if k != "attitude_kp"}
    return PolicyController(
        task_env, model.policy, gains, RESIDUAL_SCALE, normalize=model.get_env().normalize_obs
    )


def monitor(model, feedback: str, cfg: TrainConfig, base: dict[str, float]) -> dict:
    """Deterministic policy on the monitoring episodes: their falls (seed order)."""
    from training.envs import make_env
    from training.experiment import SELECT_SEED, run_episode

    env = make_env(feedback, cfg.task, pushes_per_episode=cfg.eval.pushes_per_episode)
    ctrl = policy_controller(model, env, base)
    rows = [run_episode(env, ctrl, SELECT_SEED + i) for i in range(cfg.eval.episodes)]
    env.close()
    fell = [r["fell"] for r in rows]
    return {"steps": int(model.num_timesteps), "fell": fell, "fall_rate": float(np.mean(fell))}


def actor_warmup_callback(steps: int):
    """An SB3 callback freezing the actor (`AsymmetricPolicy.actor_parameters`) for
    every update whose rollout ends at or before ``steps`` env steps, and releasing it
    after: a function of the step count alone, so a resumed run freezes the same
    updates."""
    from stable_baselines3.common.callbacks import BaseCallback

    class ActorWarmup(BaseCallback):
        def _on_rollout_end(self) -> None:
            frozen = self.num_timesteps <= steps
            for p in self.model.policy.actor_parameters():
                p.requires_grad_(not frozen)

        def _on_step(self) -> bool:
            return True

    return ActorWarmup()


def episode_log_callback(log: dict):
    """An SB3 callback appending every finished training episode to ``log["episodes"]``
    as [steps, return, length, fell]."""
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeLog(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                ep = info.get("episode")
                if ep is not None:
                    fell = bool(ep["fell"]) or bool(ep["diverged"])
                    log["episodes"].append(
                        [int(self.num_timesteps), float(ep["r"]), int(ep["l"]), fell]
                    )
            return True

    return EpisodeLog()


# ---------------------------------------------------------------------- run
def run(
    feedback: str,
    seed: int,
    run_dir: str | Path,
    cfg: TrainConfig,
    base: dict[str, float],
    *,
    stop_after: int | None = None,
    commit: str = "unknown",
) -> dict:
    """Train (or continue) one run; returns its ``done.json`` document, or the
    progress so far when ``stop_after`` steps stopped it (a simulated kill).

    Raises:
        ValueError: a run folder made with another config, condition or seed.
    """
    import torch

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    done = run_dir / "done.json"
    if done.exists() and json.loads(done.read_text())["steps"] >= cfg.n_timesteps:
        return json.loads(done.read_text())
    torch.set_num_threads(cfg.torch_threads)
    meta = {
        "feedback": feedback,
        "seed": seed,
        "base_params": base,
        "residual_scale": RESIDUAL_SCALE,
    }
    cfg_file, ck = run_dir / "config.yml", run_dir / "checkpoint.pt"
    if cfg_file.exists():
        from training.config import load_saved_config

        old, extra = load_saved_config(cfg_file)
        longer = dataclasses.replace(old, n_timesteps=cfg.n_timesteps)
        if longer.to_dict() != cfg.to_dict() or {k: extra.get(k) for k in meta} != meta:
            raise ValueError(f"{run_dir} holds a run of another config; use another folder")
        if old.n_timesteps != cfg.n_timesteps:
            if not (done.exists() or (run_dir / f"done-{old.n_timesteps}.json").exists()):
                raise ValueError(
                    f"{run_dir} holds an unfinished run of {old.n_timesteps} steps; finish it "
                    f"before changing its length to {cfg.n_timesteps}"
                )
            extend_finished_run(run_dir, old.n_timesteps, cfg, meta, extra, commit)
    else:
        save_config(cfg, cfg_file, **meta, commit=commit)
    if ck.exists():
        model, log, wall, cpu = load_checkpoint(ck, build_model, cfg, seed)
    else:
        model = build_model(cfg, make_training_venv(feedback, cfg, base), seed)
        model.get_env().seed(train_seed(seed))
        torch.manual_seed(seed)  # sampling noise independent of how the policy was built
        log, wall, cpu = {"monitor": [], "episodes": []}, 0.0, 0.0
    callback = [episode_log_callback(log)]
    if cfg.algo == "ppo" and cfg.hyperparams.actor_warmup_steps:  # SAC: in ResidualSAC
        callback.append(actor_warmup_callback(cfg.hyperparams.actor_warmup_steps))
    while model.num_timesteps < cfg.n_timesteps:
        t0, c0 = time.perf_counter(), time.process_time()
        chunk = min(cfg.eval.freq, cfg.n_timesteps - model.num_timesteps)
        model.learn(chunk, callback=callback, reset_num_timesteps=False, progress_bar=False)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        log["monitor"].append(monitor(model, feedback, cfg, base))
        save_checkpoint(ck, model, log, wall, cpu)
        write_json(run_dir / "curve.json", log)
        print(
            f"{run_dir.name}: {model.num_timesteps} steps, monitoring fall rate "
            f"{log['monitor'][-1]['fall_rate']:.3f}, {model.num_timesteps / wall:.0f} frames/s "
            f"({model.num_timesteps / cpu:.0f} per CPU-second), "
            f"{time.strftime('%H:%M:%S', time.gmtime())} UTC",
            flush=True,
        )
        if stop_after is not None and model.num_timesteps >= stop_after:
            return {"stopped_at": model.num_timesteps}
    model.save(run_dir / "model.zip")
    model.get_env().save(str(run_dir / "vecnormalize.pkl"))
    result = {
        "steps": int(model.num_timesteps),
        "train_wall_s": wall,
        "frames_per_s": model.num_timesteps / wall if wall else None,
        "train_cpu_s": cpu,
        "frames_per_cpu_s": model.num_timesteps / cpu if cpu else None,
        "monitor_fall_rate": log["monitor"][-1]["fall_rate"],
    }
    write_json(done, result)
    model.get_env().close()
    return result
