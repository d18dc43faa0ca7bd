"""Env steps/s with each force observation, as ratios to the bare env, in one run.

    python -m wrappers.tools.bench [--steps 500] [--blocks 10] [--preset effort-aware]
                                   [--clock wall|cpu]

Times ``step()`` only (zero action), the ``--steps`` of each env in ``--blocks``
interleaved blocks (`suralp_env.benchmark.paired_blocks`: one block of every env per
round, the order rotating), each env's ratio to the bare env taken per round and
printed as the median with its interquartile range: the bare ``SuralpWalk-v0``,
`SensorForceObservation` (realistic sensors) and `EstimatedForceObservation` with the
estimator at 1 kHz on the compiled core (the default, one ``update_arrays`` call per
step), on the Python reference with daqp and on the persistent OSQP path. Targets
(issue 12): the estimated-force env (``effort-aware``) at >= 0.6x the bare env, the
sensed one at >= 0.9x.

Then the start-up of ``--workers`` spawned worker processes (what ``SubprocVecEnv``
and ``AsyncVectorEnv(context="spawn")`` start): each builds an estimated env, resets
and steps it, and reports its time and how many compiled functions numba loaded
from its on-disk cache or compiled; and the wall time from creating an
``AsyncVectorEnv`` of that many spawned estimated envs to their first step.
"""

from __future__ import annotations

import dataclasses
import functools
import multiprocessing
import os
import time

import numpy as np

import suralp_env
from estimator import ConfigError, EstimatorConfig
from suralp_env.benchmark import paired_blocks, ratio_summary
from suralp_env.cli import parser, positive_int, user_errors
from wrappers import EstimatedForceObservation, SensorForceObservation


def _estimated_env(preset: str):
    return EstimatedForceObservation(suralp_env.SuralpWalkEnv(), preset)


def worker_start(preset: str) -> tuple[float, int, int]:
    """In a fresh (spawned) process: (seconds to the first estimated step, compiled
    functions loaded from numba's cache, compiled)."""
    t0 = time.perf_counter()
    env = _estimated_env(preset)
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
    from estimator.compiled import cache_stats

    return time.perf_counter() - t0, *cache_stats()


def vector_env_start(preset: str, n: int) -> float:
    """Wall time [s] from creating an ``AsyncVectorEnv`` of ``n`` spawned estimated
    envs to the end of their first step."""
    import gymnasium as gym

    t0 = time.perf_counter()
    envs = gym.vector.AsyncVectorEnv([functools.partial(_estimated_env, preset)] * n,
                                     context="spawn")  # fmt: skip
    envs.reset(seed=0)
    envs.step(np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype))
    spent = time.perf_counter() - t0
    envs.close()
    return spent


def main(argv: list[str] | None = None) -> int:
    ap = parser("wrappers.tools.bench", __doc__)
    ap.add_argument("--steps", type=positive_int, default=500, help="env steps per timing")
    ap.add_argument("--blocks", type=positive_int, default=10, help="interleaved blocks per env")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="what is timed")
    ap.add_argument("--preset", default="effort-aware", help="estimator preset")
    ap.add_argument("--workers", type=int, default=2, help="spawned workers to start (0: none)")
    args = ap.parse_args(argv)
    with user_errors(ap):
        cfg = EstimatorConfig.preset(args.preset)
    variants = {
        "bare SuralpWalk-v0": lambda: suralp_env.SuralpWalkEnv(),
        "SensorForceObservation": lambda: SensorForceObservation(suralp_env.SuralpWalkEnv()),
        f"Estimated ({args.preset}, compiled core)": lambda: EstimatedForceObservation(
            suralp_env.SuralpWalkEnv(), dataclasses.replace(cfg, core="compiled")
        ),
        f"Estimated ({args.preset}, python, daqp)": lambda: EstimatedForceObservation(
            suralp_env.SuralpWalkEnv(), dataclasses.replace(cfg, core="python")
        ),
        f"Estimated ({args.preset}, python, osqp)": lambda: EstimatedForceObservation(
            suralp_env.SuralpWalkEnv(), dataclasses.replace(cfg, solver="osqp", core="python")
        ),
    }
    try:  # the compiled core may refuse the configuration: say why and time the rest
        variants[f"Estimated ({args.preset}, compiled core)"]()
    except ConfigError as err:
        print(f"compiled core not timed: {err}")
        del variants[f"Estimated ({args.preset}, compiled core)"]
    sps = paired_blocks({name: make() for name, make in variants.items()}, args.blocks,
                        max(1, args.steps // args.blocks), clock=args.clock)  # fmt: skip
    bare = sps["bare SuralpWalk-v0"]
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores; "
          f"{args.clock} clock, {args.blocks} blocks of {max(1, args.steps // args.blocks)} "
          "steps per env")  # fmt: skip
    print(f"{'env':48s} {'steps/s':>8s} {'ratio to bare (median, quartiles)':>34s}")
    for name, v in sps.items():
        r = ratio_summary(v, bare)
        print(f"{name:48s} {np.median(v):8.0f} {r.median:12.2f} ({r.q25:.2f}-{r.q75:.2f})")
    if args.workers > 0:
        with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
            starts = pool.map(worker_start, [args.preset] * args.workers)
        for j, (sec, hits, misses) in enumerate(starts):
            print(f"spawned worker {j}: first estimated step {sec:.2f} s after building its "
                  f"env (module imports before; compiled functions loaded from the cache: "
                  f"{hits}, compiled: {misses})")  # fmt: skip
        print(f"AsyncVectorEnv(context='spawn') of {args.workers} estimated envs: first step "
              f"{vector_env_start(args.preset, args.workers):.2f} s after creation "
              f"(process start and imports included)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
