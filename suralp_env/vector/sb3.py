"""`SharedMemoryVecEnv`: a stable-baselines3 `VecEnv` over an `EnvPool`.

Same results as SB3's `DummyVecEnv` for the same seeds: float32 rewards, ``done``
flags, the reset inside the step that ends an episode, ``terminal_observation``
and ``TimeLimit.truncated`` in the infos, the resets' infos in ``reset_infos``,
seeds and options used at the next `reset` only. `step_async` starts the
workers; `step_wait` steps env 0 here, decodes its info while the workers
still step, and collects them. Needs
stable-baselines3 (the ``training`` extra).
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from suralp_env.vector.pool import EnvPool

_ATOMS = frozenset((str, bytes, int, float, bool, complex, type(None)))
"""Types `copy.deepcopy` returns as they are (so a deep copy of them can be skipped)."""
_NUMPY_SCALARS = frozenset(t for t in np.sctypeDict.values() if issubclass(t, np.number | np.bool_))
"""Numpy's numeric and bool scalar types (immutable: a copy would equal the value)."""
_IMMUTABLE = _ATOMS | _NUMPY_SCALARS


def fresh_payload(payload: tuple) -> tuple:
    """A deep copy of an ``(info, reset info)`` step payload, as `DummyVecEnv` deep-copies
    its infos: `copy.deepcopy`, but the usual step's (a flat info of Python and numpy
    scalars and numeric arrays, no reset info) without its memo and dispatch: the
    scalars are immutable, each array key gets a copy of its own (``order="K"``, as an
    array's ``__deepcopy__``; as the infos decoded from the rows, one array under two
    keys becomes two copies)."""
    info, reset_info = payload
    if reset_info is None and type(info) is dict:
        try:
            keep = _IMMUTABLE
            return {k: v if type(v) in keep else _array_copy(v) for k, v in info.items()}, None
        except _NotFlat:
            pass
    return copy.deepcopy(payload)


class _NotFlat(Exception):
    """An info value `fresh_payload` leaves to `copy.deepcopy`."""


def _array_copy(value) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype.kind in "biufc":
        return value.copy(order="K")
    raise _NotFlat


class SharedMemoryVecEnv(VecEnv):
    """``len(env_fns)`` envs stepped in parallel for SB3, env 0 in this process.

    Args: ``env_fns`` and ``pool_options`` as `suralp_env.vector.SharedMemoryVectorEnv`
    (``workers``, ``spin_us``, ``context``, ...). Errors of an env raise
    `suralp_env.vector.SubEnvError` naming its index.
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], gym.Env]],
        **pool_options: Any,
    ) -> None:
        self._pool = EnvPool(env_fns, "sb3", reward_dtype=np.float32, **pool_options)
        env0 = self._pool.local.envs[0]
        self.closed = False
        super().__init__(len(env_fns), env0.observation_space, env0.action_space)
        self.metadata = env0.metadata  # as DummyVecEnv

    @property
    def workers(self) -> int:
        """Worker processes (the main process steps the first group of envs)."""
        return len(self._pool.workers)

    def reset(self):
        per_env = {i: (self._seeds[i], self._options[i]) for i in range(self.num_envs)}
        for i, info in self._pool.run("reset", per_env).items():
            self.reset_infos[i] = info
        self._reset_seeds()
        self._reset_options()
        return self._pool.bufs.obs_copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._pool.step_async(actions)

    def step_wait(self):
        pool = self._pool
        got = pool.step_local()
        stop = got.local_stop
        here: list[tuple | None] = []
        try:  # this process's envs' infos copied while the workers step
            for i in range(stop):  # (no rows here: DummyVecEnv's deep copy of the info)
                payload = got.payloads[i]
                here.append(None if payload is None else fresh_payload(payload))
        finally:
            pool.collect(got)
        rows = pool.bufs.info_rows
        infos: list[dict[str, Any]] = []
        for i, schema in enumerate(got.schemas):
            if schema is not None:  # no episode ended: the info from its row (fresh objects)
                infos.append(schema.decode(rows, i, got.objects[i]))
                continue
            info, reset_info = here[i] if i < stop else got.payloads[i]
            infos.append(info)  # (a worker's payloads were unpickled: copies already)
            if reset_info is not None:
                self.reset_infos[i] = reset_info
        b = pool.bufs
        obs = b.obs.copy() if type(b.obs) is np.ndarray else b.obs_copy()
        return obs, b.rewards.copy(), b.terminated.copy(), infos

    def close(self) -> None:
        if hasattr(self, "_pool"):
            self._pool.close()
        self.closed = True

    def _run(self, op: str, arg: Any, indices: VecEnvIndices) -> list[Any]:
        idx = list(self._get_indices(indices))
        out = self._pool.run(op, dict.fromkeys(idx, arg))
        return [out[i] for i in idx]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._run("get_attr", attr_name, indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._run("set_attr", (attr_name, value), indices)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        return self._run("method", (method_name, method_args, method_kwargs), indices)

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return self._run("is_wrapped", wrapper_class, indices)

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"The render mode is {self.render_mode}, but this method assumes it is "
                "`rgb_array` to obtain images.",
                stacklevel=2,
            )
            return [None] * self.num_envs
        return self.env_method("render")

    def __del__(self) -> None:
        if not getattr(self, "closed", True) and hasattr(self, "_pool"):
            self._pool.close(timeout_s=1.0)
