"""`EnvGroup`: the envs one process steps, and what a vector step does to each.

The main process and every worker hold one group (a contiguous range of env
indices) and run the same code on it, so env 0 in the main process and env 3
in a worker follow the same rules. ``mode`` selects the vector API's semantics:

- ``"next_step"``, ``"same_step"``, ``"disabled"``: Gymnasium's autoreset modes,
  as `gymnasium.vector.SyncVectorEnv` applies them (an env whose episode ended
  is reset by the next step, by the same step with ``final_obs``/``final_info``,
  or never);
- ``"sb3"``: stable-baselines3's ``VecEnv`` as `DummyVecEnv` applies it (reset in
  the step that ends an episode, ``terminal_observation`` and
  ``TimeLimit.truncated`` in its info, the reset's info kept apart).

Observations, rewards and flags go straight into `SharedBuffers`; a step
returns one small Python object per env (its info) for the caller to pass on,
and `EnvGroup.encode_infos` writes those that fit a schema into the envs' info
rows (`suralp_env.vector.infos`).
An env's exception does not stop the others: it is returned as an
`ErrorReport` naming the env's index.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from suralp_env.vector.buffers import SharedBuffers
from suralp_env.vector.errors import ErrorReport
from suralp_env.vector.infos import InfoEncoder

MODES = ("next_step", "same_step", "disabled", "sb3")


class EnvGroup:
    """Envs ``start .. start + len(envs) - 1`` of a vector env, stepped by one process.

    ``picklable_errors``: reports must cross a process boundary (worker side).
    ``encoder``: writes step infos into the shared info rows (None: none are).
    """

    def __init__(
        self,
        envs: list[gym.Env],
        start: int,
        bufs: SharedBuffers,
        mode: str,
        picklable_errors: bool = False,
        encoder: InfoEncoder | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.envs, self.start, self.bufs, self.mode = envs, start, bufs, mode
        self.stop = start + len(envs)
        self.autoreset = [False] * len(envs)
        self._picklable = picklable_errors
        self.encoder = encoder
        self._step_one = getattr(self, f"_step_{mode}")

    # ------------------------------------------------------------------ step
    def step(self, dtype_char: str) -> tuple[list[Any], list[ErrorReport]]:
        """Step every env of the group with its row of the shared actions (viewed as
        ``dtype_char``); returns each env's info payload and the errors raised."""
        actions = self.bufs.actions(dtype_char)
        out: list[Any] = []
        errors: list[ErrorReport] = []
        step_one = self._step_one
        for j, env in enumerate(self.envs):
            i = self.start + j
            try:
                out.append(step_one(j, i, env, actions[i].copy()))
            except Exception as e:
                errors.append(ErrorReport.capture(i, e, self._picklable))
                out.append(None)
        return out, errors

    def encode_infos(self, payloads: list) -> tuple[dict | None, dict, dict]:
        """Write the infos of a step's ``payloads`` (from `step`) that fit a schema into
        their envs' info rows; returns (signatures of schemas new to this process or
        None, index -> object values of each written info that has some, index ->
        payload not written). A payload is written when it is an info dict (SB3: an
        ``(info, None)`` pair, i.e. no episode ended) that a schema describes."""
        enc = self.encoder
        objects: dict[int, tuple] = {}
        rest: dict[int, Any] = {}
        sb3 = self.mode == "sb3"
        for i, p in enumerate(payloads, self.start):
            if enc is None:
                rest[i] = p
                continue
            info = (p[0] if p[1] is None else None) if sb3 else p
            got = enc.encode(i, info)
            if got is None:
                rest[i] = p
            elif got:
                objects[i] = got
        return (None if enc is None else enc.take_new()), objects, rest

    def _store(self, i: int, obs, reward, terminated: bool, truncated: bool) -> None:
        b = self.bufs
        b.write_obs(i, obs)
        b.rewards[i] = reward
        b.terminated[i] = terminated
        b.truncated[i] = truncated

    def _step_next_step(self, j: int, i: int, env: gym.Env, action):
        if self.autoreset[j]:
            obs, info = env.reset()
            self._store(i, obs, 0.0, False, False)
            self.autoreset[j] = False
            return info
        obs, reward, terminated, truncated, info = env.step(action)
        b = self.bufs  # as _store, inline on the usual step
        b.write_obs(i, obs)
        b.rewards[i] = reward
        b.terminated[i] = terminated
        b.truncated[i] = truncated
        self.autoreset[j] = bool(terminated or truncated)
        return info

    def _step_disabled(self, j: int, i: int, env: gym.Env, action):
        if self.autoreset[j]:
            raise RuntimeError(
                f"env {i}'s episode ended and autoreset_mode is DISABLED: reset it "
                "(reset(options={'reset_mask': mask})) before stepping it again"
            )
        return self._step_next_step(j, i, env, action)

    def _step_same_step(self, j: int, i: int, env: gym.Env, action):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            final_obs, final_info = obs, info
            obs, info = env.reset()
            self._store(i, obs, reward, terminated, truncated)
            return (final_obs, final_info, info)
        self._store(i, obs, reward, terminated, truncated)
        return info

    def _step_sb3(self, j: int, i: int, env: gym.Env, action):
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        reset_info = None
        if done:
            info["terminal_observation"] = obs
            obs, reset_info = env.reset()
        b = self.bufs  # as _store, inline
        b.write_obs(i, obs)
        b.rewards[i] = reward
        b.terminated[i] = done
        b.truncated[i] = False
        return (info, reset_info)

    # -------------------------------------------------------------- commands
    def execute(self, op: str, per_env: dict[int, Any]) -> tuple[dict[int, Any], list]:
        """Run command ``op`` on the envs of ``per_env`` (index -> argument) in this group;
        returns (index -> result, errors). Commands: see `_OPS`."""
        fn = _OPS.get(op)
        if fn is None:
            raise ValueError(f"unknown command {op!r}; known: {sorted(_OPS)}")
        results: dict[int, Any] = {}
        errors: list[ErrorReport] = []
        for i, arg in per_env.items():
            j = i - self.start
            try:
                results[i] = fn(self, j, i, self.envs[j], arg)
            except Exception as e:
                errors.append(ErrorReport.capture(i, e, self._picklable))
        return results, errors

    def _reset(self, j: int, i: int, env: gym.Env, arg):
        seed, options = arg
        if self.mode == "sb3":  # DummyVecEnv passes options only when there are some
            obs, info = env.reset(seed=seed, **({"options": options} if options else {}))
        else:
            obs, info = env.reset(seed=seed, options=options)
        self._store(i, obs, 0.0, False, False)
        self.autoreset[j] = False
        return info

    def close(self) -> None:
        """Close every env of the group (all of them, even if one raises; the first
        exception is raised after)."""
        first = None
        for env in self.envs:
            try:
                env.close()
            except Exception as e:
                first = first or e
        if first is not None:
            raise first


def _call(group, j, i, env, arg):
    name, args, kwargs = arg
    attr = env.get_wrapper_attr(name)
    return attr(*args, **kwargs) if callable(attr) else attr


def _method(group, j, i, env, arg):
    name, args, kwargs = arg
    return env.get_wrapper_attr(name)(*args, **kwargs)


def _get_attr(group, j, i, env, name):
    return env.get_wrapper_attr(name)


def _set_wrapper_attr(group, j, i, env, arg):
    env.set_wrapper_attr(*arg)


def _set_attr(group, j, i, env, arg):
    setattr(env, *arg)


def _is_wrapped(group, j, i, env, wrapper_class):
    from stable_baselines3.common.env_util import is_wrapped

    return is_wrapped(env, wrapper_class)


def _spaces(group, j, i, env, arg):
    return env.observation_space, env.action_space


_OPS = {
    "reset": EnvGroup._reset,
    "call": _call,
    "method": _method,
    "get_attr": _get_attr,
    "set_wrapper_attr": _set_wrapper_attr,
    "set_attr": _set_attr,
    "is_wrapped": _is_wrapped,
    "spaces": _spaces,
}
"""Commands of `EnvGroup.execute`: fn(group, local index, index, env, argument)."""
