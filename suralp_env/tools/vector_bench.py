"""Vector-env throughput and step-info cost: the ``--vector`` and ``--info`` tables of
``python -m suralp_env.tools.bench``.

`vector_table` times env steps/s of 1, 2 and 4 copies of each env under six
vectorisations, in one run: Gymnasium's ``make_vec`` (``"sync"`` and
``"async"`` with shared-memory observations), stable-baselines3's
``DummyVecEnv`` and ``SubprocVecEnv``, and this project's `suralp_env.vector`
through either API (``gym-shm``, ``sb3-shm``: shared memory, spin-then-block,
env 0 in the main process, one process per core); ratios are against one copy
stepped alone in this process (``gym-sync`` with 1 env). Zero actions, episodes reset
by the vector env itself; only the stepping loop after a warm-up counts, not
the start of the workers. Every cell is measured ``repeats`` times, the rounds
interleaved, and the best is kept (a shared machine only ever slows a run down).

`info_cost` measures what one step's ``info`` costs to cross a process
boundary: its pickled size and a pickle round trip, at ``info_level="step"``
(the default) and ``"substeps"`` (everything, the info of every step before
the levels existed).

Env ids are strings: ``"wrappers:SuralpWalkEstimatedForces-v0"`` is made in
each worker by Gymnasium's ``module:id`` form (the ``wrappers`` package must
be importable); nothing here imports it.
"""

from __future__ import annotations

import functools
import os
import pickle
import time

import gymnasium as gym
import numpy as np

MODES = ("gym-sync", "gym-async", "gym-shm", "sb3-dummy", "sb3-subproc", "sb3-shm")
"""Vectorisations timed by `vector_table`."""

_SHM_OPTIONS = {
    "spin": {"load_gate": False},
    "block": {"spin_us": 0},
    "pickle": {"info_schemas": False},
}
"""`suralp_env.vector` variants, as suffixes of ``gym-shm`` and ``sb3-shm``."""

EXTRA_MODES = (
    *(
        f"{api}-shm{wait}{info}"
        for api in ("gym", "sb3")
        for wait in ("", "-spin", "-block")
        for info in ("", "-pickle")
        if wait or info
    ),
    "independent",
)
"""What `vector_table` times when asked (``--vector-modes``): ``gym-shm`` and
``sb3-shm`` with suffixes ``-spin`` (spin whatever the load: ``load_gate=False``)
or ``-block`` (never spin: ``spin_us=0``), and ``-pickle`` (pickle every step
info, as before the info schemas: ``info_schemas=False``), e.g.
``gym-shm-spin-pickle``; and ``independent``, the ceiling of any vector env:
``n`` processes (one per env, none of them this one) stepping their own env with
no communication at all, the sum of their steps/s (its CPU column: the busiest
process's CPU time per step)."""


def shm_options(mode: str) -> dict:
    """The `suralp_env.vector` options of a ``gym-shm...`` or ``sb3-shm...`` mode."""
    out: dict = {}
    for part in mode.split("-")[2:]:
        out.update(_SHM_OPTIONS[part])
    return out


ENV_IDS = {"bare": "SuralpWalk-v0", "estimated": "wrappers:SuralpWalkEstimatedForces-v0"}
"""Default envs of the tables (label -> Gymnasium id)."""


def make_vector(mode: str, env_id: str, n: int, **env_kwargs):
    """``n`` copies of ``env_id`` (made with ``env_kwargs``) vectorised by ``mode``."""
    if mode not in MODES + EXTRA_MODES:
        raise ValueError(f"mode must be one of {MODES + EXTRA_MODES}, got {mode!r}")
    if mode == "independent":
        raise ValueError("'independent' is not a vector env: time it with timed()")
    if mode.startswith("gym-shm"):
        from suralp_env.vector import make_vec

        return make_vec(env_id, n, vector_kwargs=shm_options(mode), **env_kwargs)
    if mode.startswith("gym-"):
        kind = mode.removeprefix("gym-")
        vector_kwargs = {"shared_memory": True} if kind == "async" else {}
        return gym.make_vec(
            env_id, n, vectorization_mode=kind, vector_kwargs=vector_kwargs, **env_kwargs
        )
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from suralp_env.vector.sb3 import SharedMemoryVecEnv

    fns = [functools.partial(gym.make, env_id, **env_kwargs) for _ in range(n)]
    if mode.startswith("sb3-shm"):
        return SharedMemoryVecEnv(fns, **shm_options(mode))
    kinds = {"sb3-dummy": DummyVecEnv, "sb3-subproc": SubprocVecEnv, "sb3-shm": SharedMemoryVecEnv}
    return kinds[mode](fns)


def throughput(mode: str, env_id: str, n: int, steps: int, warmup: int = 20, **env_kwargs):
    """Env steps/s (summed over the ``n`` copies) of ``steps`` vector steps after
    ``warmup`` ones, zero actions."""
    return timed(mode, env_id, n, steps, warmup, **env_kwargs)[0]


def timed(mode: str, env_id: str, n: int, steps: int, warmup: int = 20, **env_kwargs):
    """(env steps/s as `throughput`, the main process's CPU time per vector step [us],
    and for `suralp_env.vector` modes the part of it spent outside the main process's
    own envs' steps and resets and outside waiting for the workers [us], else None).

    The CPU time (this thread's, user + system) is what the main process spends per
    vector step, its own envs included; waiting blocked on workers is not counted,
    spinning is. It moves less with other jobs' load than the wall-clock rate. The
    third figure is the vector env's own work (actions, signals, infos, copies); the
    clock reads that split it off add about 1 us of their own to it."""
    if mode == "independent":
        return (*independent(env_id, n, steps, warmup, **env_kwargs), None)
    venv = make_vector(mode, env_id, n, **env_kwargs)
    try:
        space = venv.single_action_space if mode.startswith("gym-") else venv.action_space
        actions = np.zeros((n, *space.shape), dtype=space.dtype)
        if mode.startswith("gym-"):
            venv.reset(seed=list(range(n)))
        else:
            venv.seed(0)
            venv.reset()
        for _ in range(warmup):
            venv.step(actions)
        aside = _clock_envs_and_waits(venv) if "shm" in mode else None
        c0, t0 = time.thread_time(), time.perf_counter()
        for _ in range(steps):
            venv.step(actions)
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        own = None if aside is None else 1e6 * (cpu - aside[0]) / steps
        return n * steps / wall, 1e6 * cpu / steps, own
    finally:
        venv.close()


def _clock_envs_and_waits(venv) -> list[float]:
    """Wraps the main process's envs' step/reset and the waits for the workers of a
    `suralp_env.vector` env so that they add their CPU time [s] to the returned list's
    one item."""
    spent = [0.0]
    clock = time.thread_time

    def clocked(fn):
        def run(*args, **kwargs):
            c = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[0] += clock() - c

        return run

    pool = venv._pool
    for env in pool.local.envs:
        env.step, env.reset = clocked(env.step), clocked(env.reset)
    for w in pool.workers:
        w.res.wait = clocked(w.res.wait)
    return spent


def _independent_one(env_id: str, steps: int, warmup: int, env_kwargs: dict, barrier, queue):
    """One process of `independent`: step an env of its own, report (steps/s, CPU us)."""
    module, _, name = env_id.rpartition(":")
    if module:
        __import__(module)
    import suralp_env  # noqa: F401  (registers the ids)

    env = gym.make(name, **env_kwargs)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)

    def run(k: int) -> None:
        for _ in range(k):
            terminated, truncated = env.step(zero)[2:4]
            if terminated or truncated:
                env.reset()

    run(warmup)
    barrier.wait()
    c0, t0 = time.thread_time(), time.perf_counter()
    run(steps)
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    env.close()
    queue.put((steps / wall, 1e6 * cpu / steps))


def independent(env_id: str, n: int, steps: int, warmup: int = 20, **env_kwargs):
    """(summed steps/s, the largest CPU us per step) of ``n`` processes each stepping its
    own copy of ``env_id`` with zero actions, started together and never talking: what
    ``n`` envs on this machine can reach without any vector env's cost."""
    import multiprocessing as mp

    ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
    barrier, queue = ctx.Barrier(n), ctx.Queue()
    args = (env_id, steps, warmup, env_kwargs, barrier, queue)
    procs = [ctx.Process(target=_independent_one, args=args) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        got = [queue.get(timeout=600) for _ in procs]
    finally:
        for p in procs:
            p.join(10)
            if p.exitcode is None:
                p.kill()
                p.join()
    return sum(r[0] for r in got), max(r[1] for r in got)


def vector_table(
    env_ids: dict[str, str] | None = None,
    counts: tuple[int, ...] = (1, 2, 4),
    modes: tuple[str, ...] = MODES,
    steps: int = 300,
    repeats: int = 3,
    log=print,
) -> dict[tuple[str, str, int], float]:
    """Best steps/s of every (env label, mode, count) over ``repeats`` rounds; prints a
    Markdown table (via ``log``) with each cell's ratio to one env alone in this process,
    then one of the main process's CPU time per vector step (`timed`, the least of the
    rounds)."""
    env_ids = ENV_IDS if env_ids is None else env_ids
    modes = ("gym-sync", *(m for m in modes if m != "gym-sync"))  # the baseline first
    out: dict[tuple[str, str, int], float] = {}
    cpu: dict[tuple[str, str, int], float] = {}
    own: dict[tuple[str, str, int], float] = {}
    load = [os.getloadavg()[0]]
    for r in range(repeats):
        for label, env_id in env_ids.items():
            for mode in modes:
                for n in counts:
                    key = (label, mode, n)
                    rate, us, mine = timed(mode, env_id, n, steps)
                    out[key] = max(out.get(key, 0.0), rate)
                    cpu[key] = min(cpu.get(key, np.inf), us)
                    if mine is not None:
                        own[key] = min(own.get(key, np.inf), mine)
                    log(
                        f"round {r + 1}: {label:10s} {mode:12s} {n} envs {rate:8.0f} steps/s, "
                        f"main CPU {us:6.0f} us a vector step"
                    )
        load.append(os.getloadavg()[0])
    log(
        f"\nenv steps/s (x one env alone), best of {repeats}, {steps} vector steps after 20, "
        f"zero actions, {os.cpu_count()} cores, 1-min load {min(load):.2f}-{max(load):.2f}\n"
    )
    log("| env | vectorisation | " + " | ".join(f"{n} envs" for n in counts) + " |")
    log("|---|---|" + "---|" * len(counts))
    for label in env_ids:
        one = out[(label, "gym-sync", 1)]
        for mode in modes:
            cells = " | ".join(
                f"{out[(label, mode, n)]:.0f} ({out[(label, mode, n)] / one:.2f}x)" for n in counts
            )
            log(f"| {label} | {mode} | {cells} |")
    log("\nmain-process CPU time per vector step [us], least of the rounds\n")
    log("| env | vectorisation | " + " | ".join(f"{n} envs" for n in counts) + " |")
    log("|---|---|" + "---|" * len(counts))
    for label in env_ids:
        for mode in modes:
            cells = " | ".join(f"{cpu[(label, mode, n)]:.0f}" for n in counts)
            log(f"| {label} | {mode} | {cells} |")
    shm = [m for m in modes if "shm" in m]
    if shm:
        log(
            "\nof which outside the main process's own env steps and the waits for the "
            "workers [us] (suralp_env.vector's own work), least of the rounds\n"
        )
        log("| env | vectorisation | " + " | ".join(f"{n} envs" for n in counts) + " |")
        log("|---|---|" + "---|" * len(counts))
        for label in env_ids:
            for mode in shm:
                cells = " | ".join(f"{own[(label, mode, n)]:.0f}" for n in counts)
                log(f"| {label} | {mode} | {cells} |")
    return out


def step_info(env_id: str, steps: int = 5, **env_kwargs) -> dict:
    """The info of the ``steps``-th zero-action step of ``env_id`` (default level)."""
    env = gym.make(env_id, **env_kwargs)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    for _ in range(steps):
        info = env.step(zero)[4]
    env.close()
    return info


def info_cost(env_id: str, steps: int = 200, **env_kwargs) -> dict[str, tuple[float, float]]:
    """{info_level: (mean pickled bytes per step, pickle round trip us per step)}."""
    out = {}
    for level in ("step", "substeps"):
        env = gym.make(env_id, info_level=level, **env_kwargs)
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        infos = [env.step(zero)[4] for _ in range(steps)]
        env.close()
        blobs = [pickle.dumps(i, protocol=pickle.HIGHEST_PROTOCOL) for i in infos]
        t0 = time.perf_counter()
        for i in infos:
            pickle.loads(pickle.dumps(i, protocol=pickle.HIGHEST_PROTOCOL))
        spent = time.perf_counter() - t0
        out[level] = (float(np.mean([len(b) for b in blobs])), 1e6 * spent / steps)
    return out


def info_table(env_ids: dict[str, str] | None = None, log=print) -> None:
    """Prints `info_cost` of each env as a Markdown table."""
    env_ids = ENV_IDS if env_ids is None else env_ids
    log("| env | info_level | bytes per step | pickle round trip |")
    log("|---|---|---|---|")
    for label, env_id in env_ids.items():
        for level, (size, us) in info_cost(env_id).items():
            log(f"| {label} | {level} | {size:.0f} | {us:.0f} us |")
