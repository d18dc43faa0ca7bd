"""The shared memory of a `suralp_env.vector` pool: what crosses processes without a pipe.

One block of each, created by the main process before the workers start and
inherited by them (``multiprocessing`` shared ctypes, so any start method works):

- observations, (n_envs, ...) in the observation space's layout and dtype
  (Gymnasium's `create_shared_memory`, any space it supports: Box, Discrete,
  MultiDiscrete, MultiBinary, Dict, Tuple);
- actions, (n_envs, *action shape) as raw bytes, viewed in the dtype of the
  actions passed to each step (8 bytes an element at most), so an env gets the
  very values and dtype a `SyncVectorEnv` would pass it;
- rewards (n_envs,) float64 (Gymnasium) or float32 (SB3, as `DummyVecEnv`),
  terminated and truncated (n_envs,) bool (SB3: ``terminated`` holds ``done``);
- a control block of int64 per worker (`CTL_STRIDE` slots: sequence counters of
  the two `channel.Signal` directions on separate cache lines, the command, the
  action dtype, the reply status and the length of the reply's pickled blob);
- one blob buffer per worker (``blob_bytes``) for what a step's reply pickles
  (new info schemas, object values, infos that fit no schema);
- an info row of ``info_bytes`` per env, where its step info's numeric values
  go when a schema fits (`suralp_env.vector.infos`), and each env's schema id
  (n_envs,) int64.
"""

from __future__ import annotations

import copy

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import create_shared_memory, read_from_shared_memory

CTL_STRIDE = 16
"""int64 slots of the control block per worker (128 bytes: two cache lines)."""
CMD_SEQ, CMD, CMD_DTYPE = 0, 1, 2  # written by the main process
RES_SEQ, STATUS, BLOB_LEN = 8, 9, 10  # written by the worker

_ACTION_SPACES = (spaces.Box, spaces.Discrete, spaces.MultiDiscrete, spaces.MultiBinary)


def obs_writer(space: spaces.Space, views):
    """A function ``write(i, obs)`` storing one env's observation into row ``i`` of
    ``views`` (as returned by `read_from_shared_memory` for ``space``)."""
    if isinstance(space, spaces.Dict):
        parts = [(k, obs_writer(s, views[k])) for k, s in space.spaces.items()]

        def write(i, obs):
            for k, w in parts:
                w(i, obs[k])

        return write
    if isinstance(space, spaces.Tuple):
        parts = [obs_writer(s, v) for s, v in zip(space.spaces, views, strict=True)]

        def write(i, obs):
            for w, o in zip(parts, obs, strict=True):
                w(i, o)

        return write

    def write(i, obs):
        views[i] = obs

    return write


class SharedBuffers:
    """Shared arrays of ``n_envs`` envs and ``n_workers`` workers (see the module doc).

    Picklable only while a `multiprocessing` process starts (as shared ctypes are):
    the workers rebuild their numpy views from the same memory.
    """

    def __init__(
        self,
        ctx,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        n_envs: int,
        n_workers: int,
        reward_dtype: type = np.float64,
        blob_bytes: int = 1 << 18,
        info_bytes: int = 1 << 13,
    ) -> None:
        if not isinstance(action_space, _ACTION_SPACES):
            names = ", ".join(s.__name__ for s in _ACTION_SPACES)
            raise ValueError(f"action space must be one of {names}, got {action_space}")
        if blob_bytes < 1:
            raise ValueError(f"blob_bytes must be >= 1, got {blob_bytes}")
        if info_bytes < 0 or info_bytes % 16:
            raise ValueError(f"info_bytes must be a multiple of 16 >= 0, got {info_bytes}")
        self.observation_space, self.action_space = observation_space, action_space
        self.n_envs, self.n_workers, self.blob_bytes = n_envs, n_workers, blob_bytes
        self.info_bytes = info_bytes
        self.reward_dtype = np.dtype(reward_dtype)
        self._act_size = int(np.prod(action_space.shape, dtype=np.int64))
        self._raw = {
            "obs": create_shared_memory(observation_space, n=n_envs, ctx=ctx),
            "actions": ctx.RawArray("b", max(1, n_envs * self._act_size * 8)),
            "rewards": ctx.RawArray("b", n_envs * self.reward_dtype.itemsize),
            "flags": ctx.RawArray("b", 2 * n_envs),
            "control": ctx.RawArray("q", CTL_STRIDE * max(1, n_workers)),
            "blobs": ctx.RawArray("b", max(1, n_workers) * blob_bytes),
            "info_rows": ctx.RawArray("b", max(1, n_envs * info_bytes)),
            "info_ids": ctx.RawArray("q", n_envs),
        }
        self._attach()

    def _attach(self) -> None:
        raw, n = self._raw, self.n_envs
        self.obs = read_from_shared_memory(self.observation_space, raw["obs"], n=n)
        self.write_obs = obs_writer(self.observation_space, self.obs)
        self.rewards = np.frombuffer(raw["rewards"], dtype=self.reward_dtype)
        flags = np.frombuffer(raw["flags"], dtype=np.bool_)
        self.terminated, self.truncated = flags[:n], flags[n:]
        self.control = memoryview(raw["control"]).cast("B").cast("q")
        self._blobs = memoryview(raw["blobs"]).cast("B")
        self._act_bytes = np.frombuffer(raw["actions"], dtype=np.uint8)
        self._act_views: dict[str, np.ndarray] = {}
        self._act_shape = (n, *self.action_space.shape)
        self._last_put: tuple | None = None  # (dtype, its char, the actions' view of it)
        rows = np.frombuffer(raw["info_rows"], dtype=np.uint8)
        self.info_rows = rows[: n * self.info_bytes].reshape(n, self.info_bytes)
        self.info_ids = np.frombuffer(raw["info_ids"], dtype=np.int64)

    def actions(self, dtype_char: str) -> np.ndarray:
        """The action block viewed as ``np.dtype(dtype_char)``, shape (n_envs, *action shape)."""
        view = self._act_views.get(dtype_char)
        if view is None:
            dt = np.dtype(dtype_char)
            count = self.n_envs * self._act_size
            view = self._act_bytes[: count * dt.itemsize].view(dt)
            view = self._act_views[dtype_char] = view.reshape(
                (self.n_envs, *self.action_space.shape)
            )
        return view

    def put_actions(self, actions) -> str:
        """Store a batch of actions (n_envs, *action shape); returns its dtype character.

        Raises ValueError for a wrong shape or a non-numeric dtype."""
        a = actions if type(actions) is np.ndarray else np.asarray(actions)
        if a.shape != self._act_shape:
            raise ValueError(f"actions must have shape {self._act_shape}, got {a.shape}")
        dtype = a.dtype
        last = self._last_put
        if last is None or dtype is not last[0]:  # checked once per dtype in a row
            if dtype.kind not in "biuf" or dtype.itemsize > 8 or not dtype.isnative:
                raise ValueError(f"actions must be a numeric array of <= 8-byte items, got {dtype}")
            last = self._last_put = (dtype, dtype.char, self.actions(dtype.char))
        last[2][...] = a
        return last[1]

    def blob(self, worker: int) -> memoryview:
        """Worker ``worker``'s blob buffer (``blob_bytes`` bytes)."""
        b = self.blob_bytes
        return self._blobs[worker * b : (worker + 1) * b]

    def obs_copy(self):
        """A copy of every env's observation, structured as the space (ndarray, dict, tuple)."""
        obs = self.obs
        return obs.copy() if isinstance(obs, np.ndarray) else copy.deepcopy(obs)

    def __getstate__(self) -> dict:
        keep = ("observation_space", "action_space", "n_envs", "n_workers", "blob_bytes",
                "info_bytes")  # fmt: skip
        state = {k: self.__dict__[k] for k in keep}
        state.update(reward_dtype=self.reward_dtype, _act_size=self._act_size, _raw=self._raw)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._attach()
