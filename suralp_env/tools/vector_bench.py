"""Vector envs to benchmark and step-info cost: the modes of the ``--vector`` table
(`suralp_env.tools.vector_rounds`) and the ``--info`` table of
``python -m suralp_env.tools.bench``.

`make_vector` builds ``n`` copies of an env under one of six vectorisations:
Gymnasium's ``make_vec`` (``"sync"`` and ``"async"`` with shared-memory
observations), stable-baselines3's ``DummyVecEnv`` and ``SubprocVecEnv``, and
this project's `suralp_env.vector` through either API (``gym-shm``, ``sb3-shm``:
shared memory, spin-then-block, env 0 in the main process, one process per
core), or a variant of the last two (`EXTRA_MODES`).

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
import pickle
import time

import gymnasium as gym
import numpy as np

MODES = ("gym-sync", "gym-async", "gym-shm", "sb3-dummy", "sb3-subproc", "sb3-shm")
"""Vectorisations timed by `vector_rounds.vector_table` by default."""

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
"""What `vector_rounds.vector_table` times when asked (``--vector-modes``): ``gym-shm`` and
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
        raise ValueError("'independent' is not a vector env (see vector_rounds)")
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
