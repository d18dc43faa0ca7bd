"""`WindowedPushes`: a fixed number of trunk pushes per episode, one per time window.

The prototype of ``shared/training-notes.md`` trained with three pushes per
episode, one in each 2.5 s window of 1-8.5 s, and tested on single-push episodes
(one push at a random time in 1-8.5 s). The env's own push schedule (a random
interval between pushes) cannot give either exactly, so this wrapper draws the
schedule at every reset, from the env's ``np_random`` (a seed repeats exactly),
and hands it to the env (`SuralpWalkEnv.schedule_pushes`), which applies it
through its own push path. Build the env with ``push_force_range_n=None``.

Each push: magnitude U(lo, hi) N, horizontal direction U(0, 2 pi), start time
uniform in its window (rounded to a control step), ``duration_s`` long. The
force at the start of the current step is reported in ``info["push_force_n"]``
((3,) N, world axes); the env's ``info["truth"]["push_force"]`` has it per substep.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class WindowedPushes(gym.Wrapper):
    """``n_pushes`` pushes per episode, one in each equal part of ``window_s``.

    Args:
        env: a ``SuralpWalk-v0`` env (possibly wrapped) built without its own pushes.
        n_pushes: pushes per episode (0: none).
        window_s: (start, end) of the span the windows divide [s].
        force_range_n: push magnitude U(lo, hi) [N].
        duration_s: length of each push [s].
    """

    def __init__(
        self,
        env: gym.Env,
        n_pushes: int,
        window_s: tuple[float, float],
        force_range_n: tuple[float, float],
        duration_s: float,
    ) -> None:
        super().__init__(env)
        inner = env.unwrapped
        if inner.push_force_range_n is not None:
            raise ValueError("build the env with push_force_range_n=None (pushes come from here)")
        if n_pushes < 0:
            raise ValueError(f"n_pushes must be >= 0, got {n_pushes}")
        if not 0.0 <= window_s[0] < window_s[1]:
            raise ValueError(f"window_s must be (start, end) with 0 <= start < end, got {window_s}")
        if not 0.0 <= force_range_n[0] <= force_range_n[1]:
            raise ValueError(f"force_range_n must be (lo, hi), 0 <= lo <= hi, got {force_range_n}")
        if not duration_s > 0:
            raise ValueError(f"duration_s must be positive, got {duration_s}")
        self.n_pushes = n_pushes
        self.window_s = (float(window_s[0]), float(window_s[1]))
        self.force_range_n = (float(force_range_n[0]), float(force_range_n[1]))
        self.duration_s = float(duration_s)
        self._inner = inner
        self.schedule: list[tuple[float, np.ndarray]] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        rng = self._inner.np_random
        edges = np.linspace(*self.window_s, self.n_pushes + 1)
        dt = self._inner.dt
        self.schedule = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            start = round(rng.uniform(a, b) / dt) * dt
            mag = rng.uniform(*self.force_range_n)
            ang = rng.uniform(0.0, 2 * np.pi)
            self.schedule.append((start, np.array([mag * np.cos(ang), mag * np.sin(ang), 0.0])))
        self.set_schedule(self.schedule)
        return obs, info

    def set_schedule(self, schedule: list[tuple[float, np.ndarray]]) -> None:
        """Use ``schedule`` [(start_s, force (3,) N)] for the rest of this episode."""
        self.schedule = list(schedule)
        self._inner.schedule_pushes([(t, f, self.duration_s) for t, f in self.schedule])

    def push_at(self, t_s: float) -> np.ndarray:
        """(3,) push force [N, world] of the control step starting at ``t_s``."""
        for start, force in self.schedule:
            if start - 1e-9 <= t_s < start + self.duration_s - 1e-9:
                return force
        return np.zeros(3)

    def step(self, action):
        force = self.push_at(self._inner.time_s)
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["push_force_n"] = force
        return obs, reward, terminated, truncated, info
