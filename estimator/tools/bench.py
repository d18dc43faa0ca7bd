"""Microseconds per 1 kHz sample of the whole pipeline, per core, backend and variant.

    python -m estimator.tools.bench [--seconds 3] [--variants paper,full-dynamics,effort-aware]
                              [--backends daqp,osqp] [--clock wall|cpu] [--block 100] [--cold]

Records ``--seconds`` of the scripted SURALP walk (``suralp_env``, for the
samples only), then times ``ContactForceEstimator.update`` (both QPs, the
orientation filter, kinematics, Kalman smoothing) on every sample for each
variant x backend, on the compiled core (``core="compiled"``, daqp only) and on
the Python reference (``core="python"``), and the compiled core's batch entry point
``update_arrays`` on 10-sample control steps (per sample). The samples run in blocks
of ``--block``, each block followed by as many ``mj_step`` s of the SURALP model from
the walk's own state at the block's first sample (`walk_states`, `StepBlocks`: the
physics the estimator runs beside, not a fall), every call and step timed: prints the
median, p90 and p99 per sample, the median ``mj_step`` of the paired blocks and the
ratio of the two medians, so a machine whose load changes during the run moves both
sides of each ratio alike. ``--clock cpu`` times in this thread's CPU time (the time
other processes take the core away is not counted). Column ``x end``: the median over
the median of 2000 consecutive mj_steps from the walk's last state, measured once
(`end_state_step_us`), the partner of this bench's earlier versions, for comparison.
Then the time to the first estimate in a fresh process (numba's on-disk cache;
``--cold`` also times a compile from scratch into an empty cache). Targets (issue
12): ``paper`` <= 15 us and <= 0.5 x mj_step, ``effort-aware`` <= 25 us and <= 0.8 x,
``full-dynamics`` <= 20 us.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
import warnings
from typing import NamedTuple

import gymnasium as gym
import mujoco
import numpy as np

from estimator.config import EstimatorConfig
from estimator.errors import ConfigError
from estimator.pipeline import ContactForceEstimator
from estimator.sample import Sample
from suralp_env.benchmark import CLOCKS
from suralp_env.cli import parser, positive_float, positive_int

BACKENDS = ("daqp", "osqp", "qpsolvers:quadprog", "qpsolvers:osqp")


def walk_states(env, steps: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(integration states, controls) of ``env`` (a SuralpWalk-v0) after each of the
    first ``steps`` env steps of the zero-action walk from ``reset(seed)``: the walk
    `record_walk` records (the same env, seed and actions)."""
    inner = env.unwrapped
    env.reset(seed=seed)
    model, data = inner.model, inner.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    states, ctrls = [], []
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(zero)
        st = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, st, spec)
        states.append(st)
        ctrls.append(data.ctrl.copy())
        if terminated or truncated:
            break
    return np.array(states), np.array(ctrls)


class StepBlocks:
    """Blocks of ``mj_step`` of the SURALP model from the walk's own states (the timing
    partner of the estimator's blocks: the block of samples ``a:b`` is paired with
    steps from the walk's state at sample ``a``, its controls held); ``now``: the
    run's clock (`CLOCKS`)."""

    def __init__(self, model: mujoco.MjModel, states: np.ndarray, ctrls: np.ndarray,
                 substeps: int, now) -> None:  # fmt: skip
        self.model, self.data = model, mujoco.MjData(model)
        self.states, self.ctrls, self.substeps = states, ctrls, substeps
        self.now = now

    def run(self, start: int, times: np.ndarray) -> None:
        """One block from the state at sample ``start``: ``len(times)`` steps, each
        one's time [s] on the clock ``now``."""
        now = self.now
        j = min(start // self.substeps, len(self.states) - 1)
        d, model, step = self.data, self.model, mujoco.mj_step
        mujoco.mj_setState(model, d, self.states[j], mujoco.mjtState.mjSTATE_INTEGRATION)
        d.ctrl[:] = self.ctrls[j]
        mujoco.mj_forward(model, d)
        for i in range(len(times)):
            t0 = now()
            step(model, d)
            times[i] = now() - t0


class Timing(NamedTuple):
    """Times of single calls [us] on the run's clock: the estimator's (per sample) and
    those of the mj_steps in the blocks paired with its blocks."""

    call_us: np.ndarray
    step_us: np.ndarray

    @property
    def ratio(self) -> float:
        """Median call over median mj_step (both from the same interleaved blocks)."""
        return float(np.median(self.call_us) / np.median(self.step_us))


def paired_step_blocks(run_block, n: int, block: int, steps: StepBlocks) -> Timing:
    """``run_block(start, stop, times)`` (the samples ``start:stop``, writing each call's
    time into ``times``) in blocks of ``block`` samples, each block followed by
    ``block`` mj_steps (`StepBlocks`) timed on the same clock."""
    used = n // block * block
    times, step_times = np.empty(used), np.empty(used)
    for j in range(0, used, block):
        run_block(j, j + block, times)
        steps.run(j, step_times[j : j + block])
    return Timing(times * 1e6, step_times * 1e6)


def time_variant(robot, cfg: EstimatorConfig, samples: list[Sample], block: int,
                 steps: StepBlocks) -> Timing:  # fmt: skip
    """``update`` per sample (after one warm-up pass), paired with mj_step blocks."""
    est = ContactForceEstimator(robot, cfg)
    now = steps.now

    def run_block(a: int, b: int, times: np.ndarray) -> None:
        update = est.update
        for i in range(a, b):
            t0 = now()
            update(samples[i])
            times[i] = now() - t0

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in samples[:200]:
            est.update(s)
        est.reset()
        return paired_step_blocks(run_block, len(samples), block, steps)


def time_batches(robot, cfg: EstimatorConfig, rec, block: int, steps: StepBlocks,
                 k: int = 10) -> Timing:  # fmt: skip
    """``update_arrays`` on k-sample control steps (time per sample: the call's over
    k), paired with mj_step blocks of ``block`` (rounded to whole control steps)."""
    est = ContactForceEstimator(robot, cfg)
    s, n = rec.sensors, len(rec.t_s)
    dt = float(rec.t_s[1] - rec.t_s[0])
    now = steps.now

    def run_block(a: int, b: int, times: np.ndarray) -> None:
        for j in range(a, b, k):
            sl = slice(j, j + k)
            t0 = now()
            est.update_arrays(s["accelerometer"][sl], s["gyro"][sl], s["joint_pos"][sl],
                              rec.planned_contact[sl], dt, joint_vel=s["joint_vel"][sl],
                              joint_effort=s["joint_effort"][sl])  # fmt: skip
            times[sl] = (now() - t0) / k

    block = max(k, block // k * k)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_block(0, n - n % k, np.empty(n))  # warm-up pass
        est.reset()
        return paired_step_blocks(run_block, n - n % k, block, steps)


_FRESH = """
import time; t0 = time.perf_counter()
import numpy as np
from estimator import ContactForceEstimator, EstimatorConfig, Sample
from wrappers.suralp import suralp_robot
from estimator.compiled import cache_stats
import suralp_env
env = suralp_env.SuralpWalkEnv()
robot = suralp_robot(env)
t1 = time.perf_counter()
est = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
est.update(Sample(accelerometer=[0, 0, 9.81], gyro=np.zeros(3), joint_pos=np.zeros(12),
                  joint_effort=np.zeros(12), contact=[True, True], dt_s=1e-3))
t2 = time.perf_counter()
hits, misses = cache_stats()
print(t1 - t0, t2 - t1, misses, hits)
"""


def fresh_process(cache_dir: str | None = None) -> tuple[float, float, int, int]:
    """(imports + model s, first estimate s, cache misses, hits) in a new interpreter."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    a, b, m, h = out.stdout.split()[-4:]
    return float(a), float(b), int(m), int(h)


def end_state_step_us(model: mujoco.MjModel, qpos: np.ndarray, ctrl: np.ndarray,
                      n: int = 2000) -> float:  # fmt: skip
    """Median wall time [us] of ``n`` consecutive ``mj_step`` s from the walk's last state
    with its controls held: the partner this bench used before it paired blocks (the
    robot then stands or falls with both feet down: more contacts than in the walk)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        mujoco.mj_step(model, data)
        times[i] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


def _row(name: str, backend: str, t: Timing, end_us: float) -> None:
    c = t.call_us
    print(f"{name:30s} {backend:20s} {np.median(c):10.1f} {np.percentile(c, 90):8.1f} "
          f"{np.percentile(c, 99):8.1f} {np.median(t.step_us):8.1f} {t.ratio:10.2f} "
          f"{np.median(c) / end_us:8.2f}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = parser("estimator.tools.bench", __doc__)
    ap.add_argument(
        "--seconds", type=positive_float, default=3.0, help="walk time to sample, s (1 kHz samples)"
    )
    ap.add_argument(
        "--variants", default="paper,full-dynamics,effort-aware", help="comma-separated presets"
    )
    ap.add_argument("--backends", default="daqp,osqp", help=f"comma-separated, of {BACKENDS}")
    ap.add_argument("--cold", action="store_true", help="also time a compile from scratch")
    ap.add_argument("--clock", choices=tuple(CLOCKS), default="wall",
                    help="clock of the paired blocks (cpu: this thread's CPU time)")  # fmt: skip
    ap.add_argument("--block", type=positive_int, default=100,
                    help="samples per block (each paired with as many mj_steps)")  # fmt: skip
    args = ap.parse_args(argv)
    from suralp_env.rollout import record_walk
    from wrappers.suralp import suralp_robot

    rec = record_walk(seed=0, max_episode_steps=int(round(args.seconds / 0.01)))
    env = rec.env
    robot = suralp_robot(env)
    s = rec.sensors
    dt = float(rec.t_s[1] - rec.t_s[0])
    samples = [
        Sample(accelerometer=s["accelerometer"][i], gyro=s["gyro"][i],
               joint_pos=s["joint_pos"][i], joint_vel=s["joint_vel"][i],
               joint_effort=s["joint_effort"][i], contact=rec.planned_contact[i], dt_s=dt)
        for i in range(len(rec.t_s))
    ]  # fmt: skip
    block = min(args.block, len(samples))
    n_sub = env.unwrapped.n_substeps
    states, ctrls = walk_states(gym.make("SuralpWalk-v0"), len(samples) // n_sub)
    steps = StepBlocks(env.unwrapped.model, states, ctrls, n_sub, CLOCKS[args.clock])
    print(
        f"{len(samples)} samples in blocks of {block}, each followed by {block} mj_steps "
        f"of the SURALP model from the walk's state at the block's first sample; "
        f"{args.clock} clock"
    )
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
    end_us = end_state_step_us(env.unwrapped.model, env.unwrapped.data.qpos,
                               env.unwrapped.data.ctrl)  # fmt: skip
    print(
        f"mj_step from the walk's last state (the earlier partner, 2000 in a row, wall): "
        f"{end_us:.1f} us (median); column 'x end'"
    )
    print(f"{'variant / core':30s} {'backend':20s} {'median us':>10s} {'p90 us':>8s} "
          f"{'p99 us':>8s} {'mj_step':>8s} {'x mj_step':>10s} {'x end':>8s}")  # fmt: skip
    for variant in args.variants.split(","):
        base = EstimatorConfig.preset(variant)
        compiled = dataclasses.replace(base, core="compiled")
        try:
            _row(f"{variant} compiled", "daqp (C)",
                 time_variant(robot, compiled, samples, block, steps), end_us)  # fmt: skip
            _row(f"{variant} compiled batch", "daqp (C)",
                 time_batches(robot, compiled, rec, block, steps), end_us)  # fmt: skip
        except ConfigError as err:  # the core refuses this configuration: say why, go on
            print(f"{variant} compiled: not run ({err})")
        for backend in args.backends.split(","):
            cfg = dataclasses.replace(base, solver=backend, core="python")
            _row(f"{variant} python", backend,
                 time_variant(robot, cfg, samples, block, steps), end_us)  # fmt: skip
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min) at the end")
    a, b, m, h = fresh_process()
    print(f"fresh process: imports + model {a:.2f} s, first estimate {b:.2f} s "
          f"(compiled functions loaded from the cache: {h}, compiled: {m})")  # fmt: skip
    if args.cold:
        with tempfile.TemporaryDirectory() as d:
            a, b, m, h = fresh_process(d)
            print(f"empty cache: first estimate {b:.1f} s (compiled: {m}); again: "
                  f"{fresh_process(d)[1]:.2f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
