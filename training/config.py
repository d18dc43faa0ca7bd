"""Typed training configuration, loaded from ``training/configs/<algo>.yml``.

The YAML files follow rl-baselines3-zoo's hyperparameter files: one top-level
entry per env id, holding everything a run needs. The one entry,
``SuralpWalk-v0``, serves all three feedback conditions (``none``, ``estimated``,
``sensed``): the conditions differ only in the observation, never in the task,
network, budget or normalisation. Command-line overrides are dotted keys
(``hyperparams.learning_rate=1e-4``, ``task.push_force_range_n=[200,400]``,
``n_envs=1``) whose values are parsed as YAML and checked against the field types.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

from training.config_schema import ConfigError, build, merge, nest, parse_overrides, plain

ALGOS = ("ppo", "sac")
FEEDBACKS = ("none", "estimated", "sensed")
CONFIG_ENV_ID = "SuralpWalk-v0"
"""Top-level key of the YAML files (the base env; all feedback conditions use it)."""


@dataclass
class TaskConfig:
    """The push-recovery walking task (identical for every feedback condition).

    Attributes:
        pushes_per_episode: trunk pushes per training episode, one in each equal part
            of ``push_window_s`` (`suralp_env.PushDistribution` with ``count``).
        push_window_s: span the pushes start in [s]; the default (1.0, 4.6) is two
            strides of the gait, so every phase of a stride is equally likely, and
            leaves >= 5.4 s of the walk after the push for a fall to show.
        push_force_range_n: trunk push magnitude U(lo, hi) [N], random horizontal direction.
        push_duration_s: length of each push [s].
        payload_mass_range_kg: extra trunk mass per episode U(lo, hi) [kg]; None: none.
        friction_range: foot friction per episode U(lo, hi); None: nominal 1.0.
        sensor_noise: "realistic" (`SensorNoise.realistic()`) or "ideal" IMU/encoders.
        estimator_config: estimator preset of the ``estimated`` condition.
        max_episode_steps: episode cap in control steps (1010 = the paper's 10.1 s walk).
        footstep_scale_m, ankle_scale_rad, action_filter_alpha, com_tolerance_m,
            com_weight, upright_weight, action_weight, fall_penalty:
            `training.actions.FootstepAnkleTask` parameters (in the residual task
            ``action_weight`` weighs the residual, `training.residual.ResidualTask`).
        gravity_source: the observed gravity direction: "truth" (the simulated trunk
            orientation, as the prototype and the committed `full` run) or "imu"
            (a Mahony filter on the IMU samples, what a real robot has).
        attitude_kp: that Mahony filter's accelerometer gain [rad/s per unit error].
        trunk_tilt_scale_rad: commanded trunk tilt per unit of two more action
            components, pitch and roll (the hip strategy, `training.hip.TrunkTiltTask`)
            [rad]; 0: none, the task's own 4-dim action.
    """

    pushes_per_episode: int = 1
    push_window_s: tuple[float, float] = (1.0, 4.6)
    push_force_range_n: tuple[float, float] = (250.0, 500.0)
    push_duration_s: float = 0.1
    payload_mass_range_kg: tuple[float, float] | None = (0.0, 10.0)
    friction_range: tuple[float, float] | None = (0.7, 1.0)
    sensor_noise: Literal["realistic", "ideal"] = "realistic"
    estimator_config: str = "effort-aware"
    max_episode_steps: int = 1010
    footstep_scale_m: float = 0.10
    ankle_scale_rad: float = 0.05
    action_filter_alpha: float = 0.25
    com_tolerance_m: float = 0.1
    com_weight: float = 0.5
    upright_weight: float = 1.0
    action_weight: float = 0.1
    fall_penalty: float = 20.0
    gravity_source: Literal["truth", "imu"] = "truth"
    attitude_kp: float = 0.5
    trunk_tilt_scale_rad: float = 0.0


@dataclass
class PPOParams:
    """stable-baselines3 PPO arguments (see its documentation); ``net_arch`` for pi and vf.

    ``target_kl``: SB3's early stop of an update's epochs (None: none).
    ``actor_warmup_steps``: the residual trainer (`training.rl_train`) keeps the actor
    (its layers, action head and log std) frozen in every update whose rollout ends at
    or before this many env steps, so the critic learns values of the unchanged
    initial policy before the actor follows its advantages; 0: no warm-up.
    """

    learning_rate: float = 3e-4
    n_steps: int = 1024
    batch_size: int = 512
    n_epochs: int = 5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: list[int] = field(default_factory=lambda: [128, 128])
    log_std_init: float = -1.6
    target_kl: float | None = None
    actor_warmup_steps: int = 0


@dataclass
class SACParams:
    """stable-baselines3 SAC arguments (see its documentation).

    ``target_entropy``: the entropy the coefficient is tuned to (None: SB3's
    "auto", minus the action dimension). ``actor_warmup_steps``,
    ``actor_learning_rate``, ``residual_anchor``: the residual trainer's
    (`training.asymmetric_sac.ResidualSAC`) actor warm-up, actor learning rate
    (None: ``learning_rate``), the actor loss's weight on the squared residual
    [Q units per squared action unit] and whether exploration stays at its
    initial std (``fixed_exploration``, with a fixed ``ent_coef``).
    """

    learning_rate: float = 3e-4
    buffer_size: int = 300_000
    batch_size: int = 256
    learning_starts: int = 10_000
    tau: float = 0.005
    gamma: float = 0.99
    train_freq: int = 1
    gradient_steps: int = 1
    ent_coef: str = "auto"
    net_arch: list[int] = field(default_factory=lambda: [256, 256])
    log_std_init: float = -3.0
    target_entropy: float | None = None
    actor_warmup_steps: int = 0
    actor_learning_rate: float | None = None
    residual_anchor: float = 0.0
    fixed_exploration: bool = False


@dataclass
class NormalizeConfig:
    """`VecNormalize` settings (observation and reward normalisation)."""

    obs: bool = True
    reward: bool = True
    clip_obs: float = 10.0


@dataclass
class EvalConfig:
    """`EvalCallback` settings: deterministic episodes on separate selection seeds.

    Attributes:
        freq: evaluate every this many env steps (summed over the training envs).
        episodes: episodes per evaluation (the same seeded episodes every time).
        seed: first selection seed (training uses ``1000 * seed + i``; keep apart).
        pushes_per_episode: pushes in each selection and test episode (the
            prototype tested on single-push episodes); the rest of the task is the
            training task.
    """

    freq: int = 100_000
    episodes: int = 20
    seed: int = 1_000_000
    pushes_per_episode: int = 1


@dataclass
class TrainConfig:
    """Everything one training run needs (the resolved config is saved in the run folder).

    Attributes:
        algo: "ppo" or "sac".
        n_timesteps: training budget in env steps.
        n_envs: parallel training envs.
        vec_env: "subproc" (`SubprocVecEnv`), "dummy" (`DummyVecEnv`), "shm"
            (`suralp_env.vector.sb3.SharedMemoryVecEnv`: shared memory, env 0 in
            the main process, one process per core; the same results as
            "dummy") or "auto" (the faster of "dummy" and "shm", timed on this
            machine when the run starts: `training.envs.pick_vec_env`).
        torch_threads: torch intra-op threads (1 avoids oversubscribing 2 cores).
        normalize, eval, task: see their classes.
        hyperparams: the algorithm's arguments (`PPOParams` or `SACParams`).
    """

    algo: Literal["ppo", "sac"] = "ppo"
    n_timesteps: int = 1_500_000
    n_envs: int = 2
    vec_env: Literal["subproc", "dummy", "shm", "auto"] = "subproc"
    torch_threads: int = 1
    normalize: NormalizeConfig = field(default_factory=NormalizeConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    hyperparams: PPOParams | SACParams = field(default_factory=PPOParams)

    def validate(self) -> None:
        """Raise `ConfigError` naming the first out-of-range value."""
        checks = [
            ("n_timesteps", self.n_timesteps >= 1),
            ("n_envs", self.n_envs >= 1),
            ("torch_threads", self.torch_threads >= 1),
            ("eval.freq", self.eval.freq >= 1),
            ("eval.episodes", self.eval.episodes >= 1),
            ("task.max_episode_steps", self.task.max_episode_steps >= 1),
            ("task.pushes_per_episode", self.task.pushes_per_episode >= 0),
            ("eval.pushes_per_episode", self.eval.pushes_per_episode >= 0),
            ("task.action_filter_alpha", 0.0 < self.task.action_filter_alpha <= 1.0),
            ("task.trunk_tilt_scale_rad", 0.0 <= self.task.trunk_tilt_scale_rad <= 0.5),
            ("hyperparams.learning_rate", self.hyperparams.learning_rate > 0),
        ]
        h = self.hyperparams
        checks.append(("hyperparams.actor_warmup_steps", h.actor_warmup_steps >= 0))
        if isinstance(h, PPOParams):
            checks += [
                ("hyperparams.batch_size", h.batch_size >= 2),
                ("hyperparams.target_kl", h.target_kl is None or h.target_kl > 0),
            ]
        else:
            actor_lr = h.actor_learning_rate
            checks += [
                ("hyperparams.batch_size", h.batch_size >= 1),
                ("hyperparams.buffer_size", h.buffer_size >= h.batch_size),
                ("hyperparams.actor_learning_rate", actor_lr is None or actor_lr > 0),
                ("hyperparams.residual_anchor", h.residual_anchor >= 0),
            ]
        for key, ok in checks:
            if not ok:
                raise ConfigError(f"config key '{key}' is out of range")

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (tuples as lists), ready for YAML."""
        return plain(dataclasses.asdict(self))


HYPERPARAM_TYPES = {"ppo": PPOParams, "sac": SACParams}


def config_path(algo: str) -> Path:
    """Path of the packaged YAML file of ``algo``."""
    if algo not in ALGOS:
        raise ConfigError(f"algo must be one of {ALGOS}, got {algo!r}")
    return Path(str(resources.files("training") / "configs" / f"{algo}.yml"))


def config_from_dict(data: dict[str, Any], algo: str) -> TrainConfig:
    """A validated `TrainConfig` from a (partial) dict of one YAML entry."""
    if algo not in ALGOS:
        raise ConfigError(f"algo must be one of {ALGOS}, got {algo!r}")
    data = dict(data)
    if data.setdefault("algo", algo) != algo:
        raise ConfigError(f"config key 'algo' is {data['algo']!r} in the {algo} config")
    hyper = data.pop("hyperparams", {})
    cfg = build(TrainConfig, data, "")
    cfg.hyperparams = build(HYPERPARAM_TYPES[algo], hyper, "hyperparams.")
    cfg.validate()
    return cfg


def load_config(
    algo: str,
    overrides: dict[str, Any] | list[str] | None = None,
    path: str | Path | None = None,
) -> TrainConfig:
    """The YAML entry of ``algo`` (packaged file unless ``path``) with dotted overrides.

    Raises:
        ConfigError: unknown algo or key, wrong type or range; the message names the key.
    """
    file = Path(path) if path is not None else config_path(algo)
    with open(file, encoding="utf-8") as f:
        doc = yaml.safe_load(f) or {}
    if CONFIG_ENV_ID not in doc:
        raise ConfigError(f"{file} has no '{CONFIG_ENV_ID}' entry")
    entry = doc[CONFIG_ENV_ID]
    if isinstance(overrides, list):
        overrides = parse_overrides(overrides)
    merged = merge(entry, nest(overrides or {}))
    return config_from_dict(merged, algo)


def save_config(cfg: TrainConfig, path: str | Path, **extra: Any) -> None:
    """Write the resolved config (and ``extra`` top-level keys) as YAML, atomically (a
    run folder's config is rewritten when the run is extended: a kill mid-write must
    leave the old file or the new)."""
    doc = {**extra, CONFIG_ENV_ID: cfg.to_dict()}
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        yaml.safe_dump(doc, f, sort_keys=False)
    os.replace(tmp, path)


def load_saved_config(path: str | Path) -> tuple[TrainConfig, dict[str, Any]]:
    """Read a run folder's ``config.yml``: the config and its extra keys."""
    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict) or CONFIG_ENV_ID not in doc:
        raise ConfigError(f"{path} is not a saved training config")
    entry = doc.pop(CONFIG_ENV_ID)
    return config_from_dict(entry, entry.get("algo", "ppo")), doc
