"""Shared machinery of the two force-observation wrappers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wrappers.features import feature_bounds


class ForceFeatureWrapper(gym.Wrapper):
    """Appends [8 corner forces, 4 CoP (, 2 contact flags)] to a SuralpWalk observation.

    Subclasses implement `_reset_source()` and `_features(info) -> (forces, cop, contact)`
    for the last substep of a step; the layout, bounds and ``observation_structure``
    are the same for every source, so policies compare fairly.
    """

    def __init__(self, env: gym.Env, *, include_contact: bool = False) -> None:
        super().__init__(env)
        base = env.observation_space
        if not (isinstance(base, spaces.Box) and len(base.shape) == 1):
            raise TypeError(f"needs a flat Box observation, got {base}")
        inner = env.unwrapped
        self.points = np.asarray(inner.robot.contact_points_in_foot, dtype=float)
        self.n_corners = self.points.shape[0]
        self.include_contact = include_contact
        low, high = feature_bounds(self.points, include_contact)
        self.observation_space = spaces.Box(
            np.concatenate([base.low, low]).astype(np.float32),
            np.concatenate([base.high, high]).astype(np.float32),
            dtype=np.float32,
        )
        start = base.shape[0]
        struct = dict(getattr(env.unwrapped, "observation_structure", {}))
        struct["corner_forces"] = slice(start, start + 2 * self.n_corners)
        start += 2 * self.n_corners
        struct["cop"] = slice(start, start + 4)
        if include_contact:
            struct["contact"] = slice(start + 4, start + 6)
        self.observation_structure = struct

    def _augment(self, obs: np.ndarray, forces, cop, contact) -> np.ndarray:
        # the features (forces, CoP, flags) after the env's observation, clipped to the
        # space's bounds (the forces' [0, FORCE_LIMIT_N] among them)
        k, n2 = obs.shape[0], 2 * self.n_corners
        out = np.empty(self.observation_space.shape[0], dtype=np.float32)
        out[:k] = obs
        out[k : k + n2] = forces
        out[k + n2 : k + n2 + 4] = cop
        if self.include_contact:
            out[k + n2 + 4 :] = contact
        space = self.observation_space  # clipped in place (np.clip's wrapper costs ~5 us)
        return np.minimum(np.maximum(out, space.low, out=out), space.high, out=out)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._reset_source()
        zeros = np.zeros(2 * self.n_corners)
        contact = self.env.unwrapped.plan.contact[0].copy()  # state owns its data
        self._last = (zeros, np.zeros(4), contact)
        return self._augment(obs, zeros, np.zeros(4), contact), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if info.get("diverged"):
            forces, cop, contact = self._last
        else:
            forces, cop, contact = self._features(info)
        self._last = (forces, cop, contact)
        return self._augment(obs, forces, cop, contact), reward, terminated, truncated, info

    # to be provided by subclasses
    def _reset_source(self) -> None:
        raise NotImplementedError

    def _features(self, info: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError
