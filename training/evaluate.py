"""Deterministic evaluation of saved policies on seeded test episodes.

Each episode is scored by its return, whether it fell (or diverged), the forward
distance of the CoM, the RMS error of the CoM's forward velocity against the
plan's, and, through the estimator running beside the rollout (in the
``estimated`` condition it is the one the policy sees; otherwise a shadow copy
whose output is not observed), the estimator's accuracy under that policy
(`wrappers.ACCURACY_KEYS`).

    python -m training.evaluate RUN_DIR [--episodes 20] [--pushes 1] [--final]
    python -m training.evaluate --zero [--feedback none] [--episodes 30] [--pushes 1]

prints the mean of every figure over the seeded test episodes (``--zero``: the
scripted walker alone, zero action; ``--pushes``: pushes per episode, default the
config's ``eval.pushes_per_episode``; ``--no-estimator``: skip the shadow estimator).
"""

from __future__ import annotations

import argparse
import pickle
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from training.config import FEEDBACKS, TaskConfig, TrainConfig, load_config, load_saved_config
from training.envs import TEST_SEED, make_env

Policy = Callable[[np.ndarray], np.ndarray]

EPISODE_KEYS = (
    "return",
    "steps",
    "fell",
    "distance_m",
    "velocity_rmse_mps",
    "est_corner_rmse_n",
    "est_corner_rmse_pct_mg",
    "est_cop_rmse_ss_mm",
    "est_corner_rmse_quiet_n",
)
"""Keys of each episode row returned by `evaluate_policy_episodes`."""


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


def run_episode(
    env, policy: Policy, seed: int, frames: list | None = None, frame_every: int = 2
) -> dict[str, float]:
    """One deterministic episode; its row of `EPISODE_KEYS` (NaN where not measured)."""
    inner = env.unwrapped
    planned_speed = np.gradient(inner.plan.com[:, 0], inner.robot.timestep_s)
    obs, _ = env.reset(seed=seed)
    total, steps, x0, x1 = 0.0, 0, None, None
    sq_vel, info = [], {}
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        if frames is not None and steps % frame_every == 0:
            frames.append(env.render())
        if "truth" in info:
            com = info["truth"]["com_pos"]
            x0 = com[0, 0] if x0 is None else x0
            x1 = com[-1, 0]
            k = inner.plan.index(inner.time_s)
            sq_vel.append((info["truth"]["com_vel"][-1, 0] - planned_speed[k]) ** 2)
        if terminated or truncated:
            break
    row = {
        "return": total,
        "steps": float(steps),
        "fell": float(bool(info.get("fell")) or bool(info.get("diverged"))),
        "distance_m": float("nan") if x0 is None else float(x1 - x0),
        "velocity_rmse_mps": float(np.sqrt(np.mean(sq_vel))) if sq_vel else float("nan"),
    }
    for key in (k for k in EPISODE_KEYS if k.startswith("est_")):  # from ACCURACY_KEYS
        row[key] = float(info.get(key, float("nan")))
    return row


def evaluate_policy_episodes(
    policy: Policy,
    feedback: str,
    task: TaskConfig,
    episodes: int,
    seed0: int = TEST_SEED,
    *,
    shadow_estimator: bool = True,
    pushes_per_episode: int | None = None,
) -> list[dict[str, float]]:
    """Rows of `EPISODE_KEYS` for episodes seeded ``seed0 .. seed0 + episodes - 1``.

    ``pushes_per_episode`` overrides the task's (the config's ``eval.pushes_per_episode``
    is what selection and test use).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = make_env(
        feedback, task, shadow_estimator=shadow_estimator, pushes_per_episode=pushes_per_episode
    )
    try:
        return [run_episode(env, policy, seed0 + i) for i in range(episodes)]
    finally:
        env.close()


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """The scripted walker alone: zero footstep and ankle action."""
    return np.zeros(4, dtype=np.float32)


def summarize(rows: list[dict[str, float]]) -> dict[str, float]:
    """Mean of every key over episodes (NaN-aware; fall rate as a share)."""
    out = {}
    for key in EPISODE_KEYS:
        vals = np.array([r[key] for r in rows], dtype=float)
        out[key] = float(np.mean(vals[np.isfinite(vals)])) if np.isfinite(vals).any() else np.nan
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m training.evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("run_dir", nargs="?", default=None, help="a training.train run folder")
    ap.add_argument("--zero", action="store_true", help="zero action (the scripted walker)")
    ap.add_argument("--feedback", choices=FEEDBACKS, default="none", help="with --zero")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=TEST_SEED, help="first episode seed")
    ap.add_argument("--pushes", type=int, default=None, help="pushes per episode")
    ap.add_argument("--final", action="store_true", help="final model instead of the best")
    ap.add_argument("--no-estimator", action="store_true", help="no shadow estimator")
    args = ap.parse_args(argv)
    if (args.run_dir is None) == (not args.zero):
        ap.error("give a RUN_DIR or --zero (not both)")
    if args.zero:
        cfg, policy, feedback = load_config("ppo"), zero_policy, args.feedback
    else:
        run = load_run(args.run_dir, "final" if args.final else "best")
        cfg, policy, feedback = run.config, run.policy(), run.feedback
    pushes = cfg.eval.pushes_per_episode if args.pushes is None else args.pushes
    rows = evaluate_policy_episodes(
        policy,
        feedback,
        cfg.task,
        args.episodes,
        args.seed,
        shadow_estimator=not args.no_estimator,
        pushes_per_episode=pushes,
    )
    who = "zero action" if args.zero else str(args.run_dir)
    print(f"{who}, {feedback}, {args.episodes} episodes from seed {args.seed}, {pushes} push(es)")
    for key, value in summarize(rows).items():
        print(f"  {key:24s} {value:.4g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
