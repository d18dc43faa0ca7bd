"""Soak and fuzz: random actions, pushes, resets and bad inputs through the env and
both force wrappers, checking that nothing crashes, no observation holds NaN/inf,
and memory stays flat.

    nice -n 19 python -m wrappers.tools.soak --steps 100000 --out docs/results/soak.md

Three stacks, cycled per episode: the bare ``SuralpWalk-v0``; the estimated-force
stack (``SuralpWalkEnv`` -> `SensorGlitches` -> `EstimatedForceObservation` ->
`EstimationAccuracy`, a preset drawn per stack build, payload and a constant IMU
bias drawn per episode); the sensed-force stack (`SensorForceObservation`, with
`SensorGlitches` on the true corner forces its load cells read). Each episode:
a random seed, 0-3 scheduled pushes (up to 600 N, any horizontal direction, any
time), actions random at a random scale, a random length (resets mid-episode).
Bad inputs, each checked for the documented reaction: an action holding NaN or
of the wrong shape (``ValueError``), a step after ``terminated``
(``gymnasium.error.ResetNeeded``), glitched sensor rows (NaN, inf, 1e30; the
observation must stay finite, the estimator must report them). Every stack is
rebuilt (and closed) every ``--rebuild-every`` episodes. RSS is read from
``/proc/self/statm`` every 1000 steps.
"""

from __future__ import annotations

import gc
import json
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import suralp_env
from suralp_env import SensorNoise, substeps
from suralp_env.cli import command_line, parser, positive_int
from wrappers.accuracy import EstimationAccuracy
from wrappers.estimated import EstimatedForceObservation
from wrappers.sensed import ForceSensorModel, SensorForceObservation

GLITCHES = (np.nan, np.inf, -np.inf, 1e30, -1e30)
KINDS = ("bare", "estimated", "sensed")


class SensorGlitches(gym.Wrapper):
    """Corrupts, with probability ``p`` per step, one value of one substep row of one
    of ``keys`` (``substeps(env)["sensors"]`` fields, or ``"truth.corner_forces"``)
    with NaN, inf or 1e30, in place: the wrappers above read the corrupted arrays.
    Counts what it did in ``self.count``."""

    def __init__(self, env: gym.Env, rng: np.random.Generator, p: float, keys) -> None:
        super().__init__(env)
        self.rng, self.p, self.keys = rng, p, tuple(keys)
        self.count = 0

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        sub = substeps(self.env)
        if "sensors" in sub and self.rng.random() < self.p:
            key = self.keys[self.rng.integers(len(self.keys))]
            group, _, name = key.rpartition(".")
            arr = sub["truth" if group == "truth" else "sensors"][name]
            arr[self.rng.integers(arr.shape[0]), self.rng.integers(arr.shape[1])] = GLITCHES[
                self.rng.integers(len(GLITCHES))
            ]
            self.count += 1
        return obs, reward, terminated, truncated, info


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _build(kind: str, rng: np.random.Generator, glitch_p: float):
    """(env, glitch wrapper or None) of stack ``kind``."""
    noise = SensorNoise(
        accel_noise_std=0.02, gyro_noise_std=0.002, accel_bias_std=0.05, gyro_bias_std=0.002
    )
    kw = dict(sensor_noise=noise, payload_mass_range_kg=(0.0, 15.0))
    if kind == "bare":
        return gym.make("SuralpWalk-v0", **kw), None
    inner = suralp_env.SuralpWalkEnv(**kw)
    if kind == "estimated":
        glitch = SensorGlitches(inner, rng, glitch_p, ("accelerometer", "gyro", "joint_pos",
                                                       "joint_vel", "joint_effort"))  # fmt: skip
        preset = ("paper", "full-dynamics", "effort-aware")[rng.integers(3)]
        est = EstimatedForceObservation(glitch, preset, known_payload=bool(rng.integers(2)))
        env = EstimationAccuracy(est)
    else:
        glitch = SensorGlitches(inner, rng, glitch_p, ("truth.corner_forces",))
        env = SensorForceObservation(glitch, ForceSensorModel.realistic())
    return gym.wrappers.TimeLimit(env, suralp_env.PAPER_WALK_STEPS), glitch


def soak(
    steps: int, seed: int = 0, glitch_p: float = 0.05, bad_action_p: float = 0.01,
    rebuild_every: int = 30, rss_every: int = 1000, log=None, progress: bool = False,
) -> dict:  # fmt: skip
    """Run the soak for ``steps`` env steps in total; returns the counts and RSS trace.

    ``log`` gets a line every ``rss_every`` steps; ``progress`` shows a bar (stderr).

    Raises whatever unexpected exception a stack raises (the job's failure)."""
    rng = np.random.default_rng(seed)
    stacks = {k: _build(k, rng, glitch_p) for k in KINDS}
    c = dict(steps=0, episodes=0, falls=0, truncations=0, early_resets=0, pushes=0,
             bad_actions=0, reset_needed=0, glitches=0, estimator_failures=0,
             non_finite_obs=0, rebuilds=0)  # fmt: skip
    steps_by_kind = dict.fromkeys(KINDS, 0)
    rss = [(0, _rss_mb())]
    t0 = time.perf_counter()
    zero = np.zeros(12, dtype=np.float32)
    bar = tqdm(total=steps, desc="soak", unit="step", disable=not progress)
    while c["steps"] < steps:
        kind = KINDS[c["episodes"] % 3]
        if c["episodes"] and c["episodes"] % rebuild_every == 0 and kind == "bare":
            for env, glitch in stacks.values():
                c["glitches"] += 0 if glitch is None else glitch.count
                env.close()
            stacks = {k: _build(k, rng, glitch_p) for k in KINDS}
            c["rebuilds"] += 1
        env, glitch = stacks[kind]
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        c["episodes"] += 1
        c["non_finite_obs"] += int(not np.isfinite(obs).all())
        pushes = []
        for _ in range(rng.integers(4)):
            ang = rng.uniform(0, 2 * np.pi)
            mag = rng.uniform(0, 600)
            pushes.append((rng.uniform(0, 9), (mag * np.cos(ang), mag * np.sin(ang), 0.0),
                           rng.uniform(0.02, 0.3)))  # fmt: skip
        env.unwrapped.schedule_pushes(pushes)
        c["pushes"] += len(pushes)
        scale = float(rng.choice([0.0, 0.05, 0.3, 1.0]))
        length = int(rng.integers(20, suralp_env.PAPER_WALK_STEPS + 50))
        for _ in range(length):
            if rng.random() < bad_action_p:
                bad = np.full(12, np.nan, np.float32) if rng.integers(2) else np.zeros(11)
                try:
                    env.step(bad)
                except ValueError:
                    c["bad_actions"] += 1
                else:
                    raise AssertionError("a bad action was accepted")
            action = (scale * rng.uniform(-1, 1, 12)).astype(np.float32) if scale else zero
            obs, _, terminated, truncated, info = env.step(action)
            c["steps"] += 1
            bar.update()
            steps_by_kind[kind] += 1
            c["non_finite_obs"] += int(not np.isfinite(obs).all())
            c["estimator_failures"] += int(info.get("estimator_failures", 0))
            if c["steps"] % rss_every == 0:
                gc.collect()
                rss.append((c["steps"], _rss_mb()))
                if log:
                    log(f"{c['steps']} steps, {c['episodes']} episodes, RSS {rss[-1][1]:.1f} MB, "
                        f"{time.perf_counter() - t0:.0f} s")  # fmt: skip
            if terminated:
                c["falls"] += 1
                try:
                    env.step(zero)
                except gym.error.ResetNeeded:
                    c["reset_needed"] += 1
                else:
                    raise AssertionError("stepping after terminated did not raise ResetNeeded")
                break
            if truncated:
                c["truncations"] += 1
                break
            if c["steps"] >= steps:
                break
        else:
            c["early_resets"] += 1
    bar.close()
    for env, glitch in stacks.values():
        c["glitches"] += 0 if glitch is None else glitch.count
        env.close()
    gc.collect()
    rss.append((c["steps"], _rss_mb()))
    c["wall_s"] = time.perf_counter() - t0
    c["steps_by_kind"] = steps_by_kind
    c["rss"] = rss
    return c


def rss_summary(rss: list[tuple[int, float]]) -> dict[str, float]:
    """RSS after the first tenth of the run, at the end, and the least-squares slope
    over the second half [MB per 1e4 steps]."""
    a = np.array(rss, dtype=float)
    n = a[-1, 0]
    warm = a[a[:, 0] >= 0.1 * n]
    half = a[a[:, 0] >= 0.5 * n]
    slope = float(np.polyfit(half[:, 0], half[:, 1], 1)[0]) * 1e4 if len(half) > 2 else 0.0
    return {"rss_start_mb": float(warm[0, 1]), "rss_end_mb": float(a[-1, 1]),
            "rss_max_mb": float(a[:, 1].max()), "slope_mb_per_1e4_steps": slope}  # fmt: skip


def report(c: dict, command: str, figure: str | None) -> str:
    r = rss_summary(c["rss"])
    by = c["steps_by_kind"]
    lines = [
        "# Soak and fuzz", "", f"Command: `{command}`", "",
        "Random actions, pushes, resets and bad inputs through the bare env and both "
        "force wrappers (see `wrappers/tools/soak.py`).", "",
        "| figure | value |", "|---|---|",
        f"| env steps (bare / estimated / sensed) | {c['steps']} ({by['bare']} / "
        f"{by['estimated']} / {by['sensed']}) |",
        f"| episodes (falls / truncations / early resets) | {c['episodes']} ({c['falls']} / "
        f"{c['truncations']} / {c['early_resets']}) |",
        f"| stacks rebuilt and closed | {c['rebuilds']} |",
        f"| scheduled pushes | {c['pushes']} |",
        f"| bad actions rejected with ValueError | {c['bad_actions']} |",
        f"| steps after terminated rejected with ResetNeeded | {c['reset_needed']} |",
        f"| glitched sensor values injected | {c['glitches']} |",
        f"| estimator samples reported found=False | {c['estimator_failures']} |",
        f"| observations with NaN/inf | {c['non_finite_obs']} |",
        "| crashes | 0 (the run completed) |",
        f"| RSS after 10% of the steps / at the end / max [MB] | {r['rss_start_mb']:.1f} / "
        f"{r['rss_end_mb']:.1f} / {r['rss_max_mb']:.1f} |",
        f"| RSS slope over the second half [MB per 1e4 steps] | "
        f"{r['slope_mb_per_1e4_steps']:+.3f} |",
        f"| wall time [s] | {c['wall_s']:.0f} |",
    ]  # fmt: skip
    if figure:
        lines += ["", f"![RSS over the run]({figure})"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = parser("wrappers.tools.soak", __doc__)
    ap.add_argument("--steps", type=positive_int, default=100_000, help="env steps in all")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random actions and resets")
    ap.add_argument("--out", default=None, help="markdown report (+ .json, + _rss.png)")
    args = ap.parse_args(argv)
    c = soak(args.steps, args.seed, log=tqdm.write, progress=True)
    cmd = command_line("wrappers.tools.soak", argv)
    figure = None
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        a = np.array(c["rss"])
        fig, ax = plt.subplots(figsize=(6, 3))
        ax.plot(a[:, 0], a[:, 1])
        ax.set(xlabel="env steps", ylabel="RSS [MB]", title="soak: resident memory")
        ax.set_ylim(0, a[:, 1].max() * 1.1)
        fig.tight_layout()
        png = out.with_name(out.stem + "_rss.png")
        fig.savefig(png, dpi=100)
        figure = png.name
        out.with_suffix(".json").write_text(json.dumps(c, indent=1))
    text = report(c, cmd, figure)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
