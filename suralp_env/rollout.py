"""Record a whole scripted walk: every 1 kHz raw sample, plan and truth, stacked."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from suralp_env.gait import Phase


@dataclass
class WalkRecord:
    """A recorded episode, one row per 1 kHz substep (n rows).

    Attributes:
        sensors: raw samples (keys of ``substeps(env)["sensors"]``), each (n, ...).
        truth: ground truth (keys of ``substeps(env)["truth"]``), each (n, ...).
        planned_contact: (n, 2) bool [right, left]; planned_phase: (n,) `Phase`.
        rewards: (steps,) per env step; fell, diverged: how the episode ended.
        env: the (unwrapped) env that produced it, for its model and plan.
    """

    sensors: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    planned_contact: np.ndarray
    planned_phase: np.ndarray
    rewards: np.ndarray
    fell: bool
    diverged: bool
    env: gym.Env

    @property
    def t_s(self) -> np.ndarray:
        return self.sensors["t_s"]

    @property
    def true_contact(self) -> np.ndarray:
        """(n, 2) bool: each foot carries more than `physics.MIN_NORMAL_FORCE_N`."""
        return self.truth["contact"]

    def save_log(self, path: str) -> None:
        """Write the raw samples as a sample log (.npz) the estimator CLI reads.

        Keys follow ``docs/estimator.md`` (format version 1): ``accelerometer``
        (T, 3), ``gyro`` (T, 3), ``joint_pos`` (T, 12), ``joint_vel`` (T, 12),
        ``joint_effort`` (T, 12), ``contact`` (T, 2) (the planned schedule), ``dt_s``
        (T,), ``joint_names`` (12,); plus ``time_s`` (T,) and the ground truth
        as ``truth_<key>`` (e.g. ``truth_corner_forces`` (T, 8) N).
        """
        from suralp_env import constants as C

        s = self.sensors
        dt = float(self.env.robot.timestep_s)
        np.savez_compressed(
            path,
            accelerometer=s["accelerometer"],
            gyro=s["gyro"],
            joint_pos=s["joint_pos"],
            joint_vel=s["joint_vel"],
            joint_effort=s["joint_effort"],
            contact=self.planned_contact,
            dt_s=np.full(len(self.t_s), dt),
            joint_names=np.array(C.JOINT_NAMES, dtype=str),
            format_version=np.array(1),
            time_s=self.t_s,
            **{f"truth_{k}": v for k, v in self.truth.items()},
        )

    def touchdowns(self, contact: np.ndarray) -> list[tuple[int, int]]:
        """(sample index, foot) of every off -> on switch of ``contact`` (n, 2)."""
        on = np.diff(contact.astype(np.int8), axis=0) == 1
        rows, feet = np.nonzero(on)
        return sorted(zip((rows + 1).tolist(), feet.tolist(), strict=True))


def record_walk(
    seed: int = 0, policy=None, pushes=None, progress: bool = False, **env_kwargs
) -> WalkRecord:
    """Run one episode of ``SuralpWalk-v0`` and stack every substep's arrays
    (`suralp_env.stepinfo.substeps`).

    Args:
        seed: reset seed.
        policy: callable obs -> action; None walks with zero action.
        pushes: explicit pushes for the episode, as for `SuralpWalkEnv.schedule_pushes`
            ((start_s, force (3,) N, duration_s), ...), or None.
        progress: show a progress bar over the episode's env steps (stderr).
        **env_kwargs: passed to `gymnasium.make`.
    """
    import suralp_env  # noqa: F401  (registers the id)

    env = gym.make("SuralpWalk-v0", **env_kwargs)
    obs, _ = env.reset(seed=seed)
    if pushes is not None:
        env.unwrapped.schedule_pushes(pushes)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    sensors, truth, pc, pp, rewards = [], [], [], [], []
    fell = diverged = False
    bar = tqdm(total=env.spec.max_episode_steps, desc="walk", unit="step", disable=not progress)
    while True:
        bar.update()
        action = zero if policy is None else policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        if info.get("diverged"):
            diverged = True
            break
        sub = env.unwrapped.substeps
        sensors.append(sub["sensors"])
        truth.append(sub["truth"])
        pc.append(sub["planned_contact"])
        pp.append(sub["planned_phase"])
        if terminated or truncated:
            fell = bool(info.get("fell", False))
            break
    bar.close()

    def stack(dicts):
        return {k: np.concatenate([d[k] for d in dicts]) for k in dicts[0]}

    return WalkRecord(
        sensors=stack(sensors),
        truth=stack(truth),
        planned_contact=np.concatenate(pc),
        planned_phase=np.concatenate(pp).astype(np.int8),
        rewards=np.asarray(rewards),
        fell=fell,
        diverged=diverged,
        env=env.unwrapped,
    )


def contact_agreement(rec: WalkRecord, margin_s: float = 0.03) -> float:
    """Share of samples, outside +-margin_s of each planned switch, where the true
    contact of both feet equals the plan."""
    pc = rec.planned_contact
    switches = np.flatnonzero(np.any(np.diff(pc.astype(np.int8), axis=0) != 0, axis=1)) + 1
    dt = float(rec.t_s[1] - rec.t_s[0])
    m = int(round(margin_s / dt))
    keep = np.ones(len(pc), dtype=bool)
    for s in switches:
        keep[max(0, s - m) : s + m] = False
    return float(np.mean(np.all(rec.true_contact == pc, axis=1)[keep]))


def stance_slip(rec: WalkRecord) -> np.ndarray:
    """Horizontal drift (m) of each foot over each of its planned stance intervals."""
    pc = rec.planned_contact
    out = []
    for foot in range(2):
        c = pc[:, foot].astype(np.int8)
        starts = np.flatnonzero(np.diff(c) == 1) + 1
        ends = np.flatnonzero(np.diff(c) == -1) + 1
        starts = np.r_[0, starts] if c[0] else starts
        ends = np.r_[ends, len(c)] if c[-1] else ends
        for a, b in zip(starts, ends, strict=True):
            # skip the first/last 30 ms: touchdown and lift-off transients
            a2, b2 = a + 30, b - 30
            if b2 - a2 < 50:
                continue
            xy = rec.truth["foot_pos"][a2:b2, foot, :2]
            out.append(float(np.linalg.norm(xy[-1] - xy[0])))
    return np.asarray(out)


__all__ = ["Phase", "WalkRecord", "contact_agreement", "record_walk", "stance_slip"]
