"""Vector envs that scale on a few cores: shared memory, spin-then-block, env 0 at home.

Gymnasium's `AsyncVectorEnv` and SB3's `SubprocVecEnv` send every step through
two pipes and put every env in a worker. On a machine where a blocking
wake-up across processes is expensive (a VM such as this project's: a pipe
round trip costs about as much as a bare env step, ``docs/vector.md``) and
that has only 2 cores, that costs more than the second core gives.
Here instead (modules in this package):

- `buffers`: observations, actions, rewards, flags and each worker's pickled
  step infos live in shared memory; no pipe on the step path;
- `channel`: each side spins on a sequence counter for a bounded time (2 ms by
  default) and then blocks on a semaphore the other side always releases, so
  the counts stay balanced and nobody busy-waits while PPO trains;
- `pool`: env 0 (the first group of envs) steps in the main process while the
  workers step the others, one process per core; worker errors come back as
  `SubEnvError` naming the env, a killed worker is noticed, `close` reaps;
- `runner`: one step rule for every process (Gymnasium's autoreset modes, SB3's
  VecEnv), so results equal `SyncVectorEnv`'s and `DummyVecEnv`'s bit for bit.

Front ends: `SharedMemoryVectorEnv` (Gymnasium `VectorEnv`, and `make_vec`
below), `suralp_env.vector.sb3.SharedMemoryVecEnv` (SB3 `VecEnv`; imported from
there so that this package does not need SB3).
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym

from suralp_env.vector.errors import SubEnvError
from suralp_env.vector.gym_vector import SharedMemoryVectorEnv
from suralp_env.vector.pool import DEFAULT_SPIN_US, EnvPool, usable_cores


def make_vec(
    env_id: str,
    num_envs: int = 1,
    *,
    vector_kwargs: dict[str, Any] | None = None,
    wrappers: Sequence[Callable[[gym.Env], gym.Wrapper]] | None = None,
    **env_kwargs: Any,
) -> SharedMemoryVectorEnv:
    """`gymnasium.make_vec` with a `SharedMemoryVectorEnv`: ``num_envs`` copies of
    ``gym.make(env_id, **env_kwargs)`` (then ``wrappers``, innermost first), built
    in the process that steps them; ``vector_kwargs`` go to `SharedMemoryVectorEnv`.

    ``env_id`` may name its module (``"wrappers:SuralpWalkEstimatedForces-v0"``),
    which each worker then imports. The vector env's ``spec`` is the env's, with
    the vector arguments in its kwargs as `gymnasium.make_vec` records them.
    """
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    wrappers = list(wrappers or ())
    fn = _EnvFactory(env_id, env_kwargs, wrappers)
    venv = SharedMemoryVectorEnv([fn] * num_envs, **(vector_kwargs or {}))
    spec = copy.deepcopy(_spec(env_id))
    spec.kwargs = {**spec.kwargs, **env_kwargs, "num_envs": num_envs,
                   "vectorization_mode": "suralp_env.vector"}  # fmt: skip
    if vector_kwargs:
        spec.kwargs["vector_kwargs"] = dict(vector_kwargs)
    if wrappers:
        spec.kwargs["wrappers"] = wrappers
    venv.spec = spec
    return venv


def _spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The registered spec of ``env_id``, importing its module first (``module:id``)."""
    module, _, name = env_id.rpartition(":")
    if module:
        importlib.import_module(module)
    return gym.spec(name)


class _EnvFactory:
    """``gym.make(env_id, **kwargs)`` then the wrappers: a picklable env constructor."""

    def __init__(self, env_id: str, kwargs: dict, wrappers: list) -> None:
        self.env_id, self.kwargs, self.wrappers = env_id, kwargs, wrappers

    def __call__(self) -> gym.Env:
        env = gym.make(self.env_id, **self.kwargs)
        for w in self.wrappers:
            env = w(env)
        return env


__all__ = [
    "DEFAULT_SPIN_US",
    "EnvPool",
    "SharedMemoryVectorEnv",
    "SubEnvError",
    "make_vec",
    "usable_cores",
]
