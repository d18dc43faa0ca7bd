"""`SharedMemoryVectorEnv`: a Gymnasium `VectorEnv` over an `EnvPool`.

Same results as `gymnasium.vector.SyncVectorEnv` for the same seeds (observations,
rewards, flags and infos), at any of Gymnasium's autoreset modes (default NEXT_STEP).
A step whose infos all have one schema (`suralp_env.vector.infos`) gets its vector
info in one pass from the shared info rows; any other step's infos are merged by
Gymnasium's own ``_add_info``, env by env in index order;
env 0 steps in this process, the others in workers (`suralp_env.vector.pool`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from suralp_env.vector.pool import EnvPool

_MODE_NAMES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}


class SharedMemoryVectorEnv(VectorEnv):
    """``len(env_fns)`` envs stepped in parallel, env 0 in this process.

    Args:
        env_fns: env constructors (cloudpickled to the workers unless
            ``context="fork"``).
        copy: return copies of the observations (else a view of the shared
            buffer, overwritten by the next step).
        autoreset_mode: Gymnasium's autoreset mode (NEXT_STEP by default).
        pool_options: `EnvPool`'s ``workers``, ``spin_us``, ``context``,
            ``blob_bytes``, ``poll_s``, ``load_gate``, ``info_schemas``,
            ``info_bytes`` (defaults: one process per
            usable core, this one included; spin 2 ms then block, unless the load
            leaves no free core; "forkserver").

    Errors of an env raise `suralp_env.vector.SubEnvError` naming its index.
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], gym.Env]],
        *,
        copy: bool = True,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        **pool_options: Any,
    ) -> None:
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.copy = copy
        self._pool = EnvPool(
            env_fns, _MODE_NAMES[self.autoreset_mode], reward_dtype=np.float64, **pool_options
        )
        env0 = self._pool.local.envs[0]
        self.num_envs = len(env_fns)
        self.metadata = dict(env0.metadata)
        self.metadata["autoreset_mode"] = self.autoreset_mode
        self.render_mode = env0.render_mode
        self.single_observation_space = env0.observation_space
        self.single_action_space = env0.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    @property
    def workers(self) -> int:
        """Worker processes (the main process steps the first group of envs)."""
        return len(self._pool.workers)

    def _obs(self):
        obs = self._pool.bufs.obs
        if not self.copy:
            return obs
        return obs.copy() if type(obs) is np.ndarray else self._pool.bufs.obs_copy()

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        """Reset every env (or those of ``options["reset_mask"]``), as `SyncVectorEnv`:
        ``seed`` None, an int (env i gets seed + i) or one seed per env."""
        n = self.num_envs
        if seed is None:
            seed = [None] * n
        elif isinstance(seed, int):
            seed = [seed + i for i in range(n)]
        if len(seed) != n:
            raise ValueError(
                f"If seeds are passed as a list the length must match num_envs={n} "
                f"but got length={len(seed)}."
            )
        mask = np.ones(n, dtype=np.bool_)
        if options is not None and "reset_mask" in options:
            options = dict(options)
            mask = options.pop("reset_mask")
            if not isinstance(mask, np.ndarray) or mask.shape != (n,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a bool numpy array of shape ({n},), "
                    f"got {mask!r}"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] must contain at least one True value")
        results = self._pool.run("reset", {i: (seed[i], options) for i in range(n) if mask[i]})
        infos: dict[str, Any] = {}
        for i, info in results.items():
            infos = self._add_info(infos, info, i)
        return self._obs(), infos

    def step(self, actions):
        """Step every env (actions: (num_envs, *single action shape)); returns
        (observations, rewards float64, terminations, truncations, infos)."""
        pool = self._pool
        pool.step_async(actions)
        got = pool.step_local()
        rows = pool.bufs.info_rows
        part = None
        try:  # the merged info built while the workers step: only their values are left
            local = got.common_schema(got.local_stop)
            if local is not None:
                part = (local, local.merge_start(rows, got.objects, got.local_stop))
        finally:
            pool.collect(got)
        schema = got.common_schema()
        if part is not None and part[0] is schema:  # the usual step
            infos = schema.merge_finish(part[1], got.objects, got.local_stop)
        elif schema is not None:  # every info in its row, one schema
            infos = schema.merged(rows, got.objects)
        else:  # env by env, as SyncVectorEnv merges them
            infos: dict[str, Any] = {}
            add = self._add_info
            for j, s in enumerate(got.schemas):
                p = got.payloads[j] if s is None else s.decode(rows, j, got.objects[j])
                if type(p) is tuple:  # SAME_STEP: (final obs, final info, reset info)
                    infos = add(infos, {"final_obs": p[0], "final_info": p[1]}, j)
                    p = p[2]
                infos = add(infos, p, j)
        b = pool.bufs
        return self._obs(), b.rewards.copy(), b.terminated.copy(), b.truncated.copy(), infos

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``env.get_wrapper_attr(name)`` of every env, called with the arguments if callable."""
        out = self._pool.run("call", dict.fromkeys(range(self.num_envs), (name, args, kwargs)))
        return tuple(out.values())

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Attribute ``name`` of every env (through its wrappers)."""
        return tuple(self._pool.run("get_attr", dict.fromkeys(range(self.num_envs), name)).values())

    def set_attr(self, name: str, values: list[Any] | tuple[Any, ...] | Any) -> None:
        """Set attribute ``name`` of every env (one value, or one per env)."""
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(
                "Values must be a list or tuple with length equal to the number of environments. "
                f"Got `{len(values)}` values for {self.num_envs} environments."
            )
        self._pool.run("set_wrapper_attr", {i: (name, v) for i, v in enumerate(values)})

    def render(self) -> tuple[Any, ...]:
        """Every env's ``render()``."""
        return self.call("render")

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        return self.get_attr("np_random_seed")

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        return self.get_attr("np_random")

    def close_extras(self, **kwargs: Any) -> None:
        """End the workers and close every env."""
        if hasattr(self, "_pool"):
            self._pool.close(**kwargs)

    def __del__(self) -> None:
        if not getattr(self, "closed", True) and hasattr(self, "_pool"):
            self.close(timeout_s=1.0)
