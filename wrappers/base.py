"""Shared machinery of the two force-observation wrappers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wrappers.feature_kernels import MAX_POINTS, foot_cops, observation
from wrappers.features import MIN_FOOT_FORCE_N, cop_one, feature_bounds, foot_points

_NO_CONTACT = np.zeros(0, dtype=bool)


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
        # contiguous float arrays: what the compiled CoP (`feature_kernels`) reads
        self.foot_points = tuple(np.ascontiguousarray(p) for p in foot_points(pts))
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
        self._low, self._high = self.observation_space.low, self.observation_space.high
        self._compiled_cop = max(self.corner_counts) <= MAX_POINTS

    def _augment(self, obs: np.ndarray, forces, cop, contact) -> np.ndarray:
        # the features (forces, CoP, flags) after the env's observation, each value cast
        # to float32 and clipped to the space's bounds (the forces' [0, FORCE_LIMIT_N]
        # among them): `feature_kernels.observation`, numpy's concatenate, cast and clip
        # in one compiled call
        out = np.empty(self._low.shape[0], dtype=np.float32)
        observation(obs, forces, cop, contact if self.include_contact else _NO_CONTACT,
                    self._low, self._high, out)  # fmt: skip
        return out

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
        return self._cop_totals(forces)[0]

    def _cop_totals(self, forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(`_cop` (4,) m, each foot's total force (2,) N) of ``forces`` (n_total,) N, a
        contiguous float array (`feature_kernels.foot_cops`)."""
        if not self._compiled_cop:  # a foot longer than numpy's first summation block
            f = np.asarray(forces, dtype=float)
            nr = self.corner_counts[0]
            return cop_one(f, self.foot_points), np.array([f[:nr].sum(), f[nr:].sum()])
        cop, totals = np.empty(4), np.empty(2)
        foot_cops(forces, self.foot_points[0], self.foot_points[1], MIN_FOOT_FORCE_N, cop,
                  totals)  # fmt: skip
        return cop, totals

    # to be provided by subclasses
    def _reset_source(self) -> None:
        raise NotImplementedError

    def _features(self, info: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError
