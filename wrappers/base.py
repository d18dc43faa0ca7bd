"""Shared machinery of the two force-observation wrappers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wrappers.features import cop_one, feature_bounds, foot_points


class ForceFeatureWrapper(gym.Wrapper):
    """Appends [corner forces, 4 CoP (, 2 contact flags)] to a SuralpWalk observation.

    Subclasses implement `_reset_source()` and `_features(info) -> (forces, cop, contact)`
    for the last substep of a step; the layout, bounds and ``observation_structure``
    are the same for every source, so policies compare fairly. The corner forces are
    the right foot's, then the left's: 8 on SURALP (``points``: the env's contact
    points, or a source's own, e.g. an estimator's description whose feet differ).
    """

    def __init__(self, env: gym.Env, *, include_contact: bool = False, points=None) -> None:
        super().__init__(env)
        base = env.observation_space
        if not (isinstance(base, spaces.Box) and len(base.shape) == 1):
            raise TypeError(f"needs a flat Box observation, got {base}")
        inner = env.unwrapped
        pts = inner.robot.contact_points_in_foot if points is None else points
        self.foot_points = foot_points(pts)
        self.corner_counts = (len(self.foot_points[0]), len(self.foot_points[1]))
        same = np.array_equal(*self.foot_points)
        # (n, 2) when both feet have the same points, else the pair (for cop_from_corner_forces)
        self.points = self.foot_points[0] if same else self.foot_points
        self.n_total = sum(self.corner_counts)
        nr, nl = self.corner_counts
        self.n_corners = nr if nr == nl else None  # per foot; None when the counts differ
        self.include_contact = include_contact
        low, high = feature_bounds(self.points, include_contact)
        self.observation_space = spaces.Box(
            np.concatenate([base.low, low]).astype(np.float32),
            np.concatenate([base.high, high]).astype(np.float32),
            dtype=np.float32,
        )
        start = base.shape[0]
        struct = dict(getattr(env.unwrapped, "observation_structure", {}))
        struct["corner_forces"] = slice(start, start + self.n_total)
        start += self.n_total
        struct["cop"] = slice(start, start + 4)
        if include_contact:
            struct["contact"] = slice(start + 4, start + 6)
        self.observation_structure = struct

    def _augment(self, obs: np.ndarray, forces, cop, contact) -> np.ndarray:
        # the features (forces, CoP, flags) after the env's observation, clipped to the
        # space's bounds (the forces' [0, FORCE_LIMIT_N] among them)
        space = self.observation_space
        out = np.empty(space.shape[0], dtype=np.float32)
        # one call filling the slices in order, each value cast to float32 as a slice
        # assignment casts it
        parts = (obs, forces, cop, contact) if self.include_contact else (obs, forces, cop)
        np.concatenate(parts, out=out, casting="same_kind")
        # clipped in place (np.clip's wrapper costs ~5 us)
        return np.minimum(np.maximum(out, space.low, out=out), space.high, out=out)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._reset_source()
        zeros = np.zeros(self.n_total)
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

    def _cop(self, forces: np.ndarray) -> np.ndarray:
        """`features.cop_from_corner_forces` of one sample's corner forces (n_total,) N."""
        return cop_one(forces, self.foot_points)

    # to be provided by subclasses
    def _reset_source(self) -> None:
        raise NotImplementedError

    def _features(self, info: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError
