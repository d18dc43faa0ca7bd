"""Trunk pushes: one schedule per episode, drawn at reset from its own random stream.

A push is a constant horizontal force on the trunk's CoM for a short time. Every
push of an episode is known at reset (`PushSchedule`), drawn by a
`PushDistribution` from the env's ``"pushes"`` stream (`suralp_env.streams`), so
the pushes of a seed are the same whatever else the episode draws (sensor
noise, load cells, an estimator) and whatever the policy does.

Two ways to draw them:

- ``count=None``: a push every U(``interval_s``) s from the start of
  ``window_s`` to its end (the env's historical random pushes);
- ``count=n``: exactly ``n`` pushes, one in each of ``n`` equal parts of
  ``window_s``.

`PushDistribution.recovery()` is the push-recovery episode of the feedback
experiment: one push per episode, U(250, 500) N, 0.1 s, in a random horizontal
direction, starting uniformly in [1.0, 4.6] s. That window is exactly two
strides of the default gait (a stride is two steps of 0.9 s), so every phase of
a stride is equally likely, and at least 5.4 s of the 10.1 s walk remain after
the push ends for a fall to show (falls come 1-5 s after a push).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

_EPS_S = 1e-9


@dataclass(frozen=True)
class Push:
    """One push: ``force_n`` (3,) N in world axes from ``start_s`` for ``duration_s``."""

    start_s: float
    force_n: tuple[float, float, float]
    duration_s: float

    def __post_init__(self) -> None:
        f = np.asarray(self.force_n, dtype=float)
        if f.shape != (3,) or not np.isfinite(f).all():
            raise ValueError(f"Push.force_n must be a finite (3,) vector [N], got {self.force_n!r}")
        if not (np.isfinite(self.start_s) and self.start_s >= 0):
            raise ValueError(f"Push.start_s must be finite and >= 0 s, got {self.start_s}")
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"Push.duration_s must be finite and > 0 s, got {self.duration_s}")
        object.__setattr__(self, "force_n", tuple(float(x) for x in f))
        object.__setattr__(self, "start_s", float(self.start_s))
        object.__setattr__(self, "duration_s", float(self.duration_s))

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


class PushSchedule:
    """The pushes of one episode; ``force_at(t)`` sums those active at time ``t`` (s)."""

    def __init__(self, pushes: Iterable[Push | tuple] = ()) -> None:
        items = []
        for p in pushes:
            if not isinstance(p, Push):
                try:
                    start, force, duration = p
                except (TypeError, ValueError):
                    raise ValueError(
                        f"a push is a Push or (start_s, force (3,) N, duration_s), got {p!r}"
                    ) from None
                p = Push(start, force, duration)
            items.append(p)
        self.pushes: tuple[Push, ...] = tuple(sorted(items, key=lambda q: q.start_s))
        self._starts = np.array([p.start_s for p in self.pushes])
        self._ends = np.array([p.end_s for p in self.pushes])
        self._forces = np.array([p.force_n for p in self.pushes]).reshape(-1, 3)

    def __len__(self) -> int:
        return len(self.pushes)

    def __iter__(self):
        return iter(self.pushes)

    def force_at(self, t_s: float) -> np.ndarray:
        """(3,) N, world axes: the sum of the pushes active at ``t_s``."""
        on = (self._starts - _EPS_S <= t_s) & (t_s < self._ends - _EPS_S)
        return self._forces[on].sum(axis=0) if on.any() else np.zeros(3)

    def as_list(self) -> list[tuple[float, tuple[float, float, float], float]]:
        """[(start_s, force (3,) N, duration_s)]: JSON-friendly."""
        return [(p.start_s, p.force_n, p.duration_s) for p in self.pushes]


@dataclass(frozen=True)
class PushDistribution:
    """How an episode's pushes are drawn (SI units; see the module docstring).

    Attributes:
        force_range_n: push magnitude U(lo, hi), N, horizontal.
        duration_s: length of each push, s.
        count: pushes per episode, one per equal part of ``window_s``; None: a push
            every U(``interval_s``) s.
        window_s: (start, end) of the span in which pushes start, s; with
            ``count=None`` the first push comes U(``interval_s``) after its start.
            ``end`` beyond the episode just means no push after the episode ends.
        interval_s: time between push starts with ``count=None``, U(lo, hi), s.
    """

    force_range_n: tuple[float, float] = (250.0, 500.0)
    duration_s: float = 0.1
    count: int | None = None
    window_s: tuple[float, float] = (0.0, float("inf"))
    interval_s: tuple[float, float] = (2.0, 4.0)

    def __post_init__(self) -> None:
        for name in ("force_range_n", "window_s", "interval_s"):
            v = tuple(float(x) for x in np.asarray(getattr(self, name), dtype=float).ravel())
            if len(v) != 2 or not (0 <= v[0] <= v[1]) or np.isnan(v).any():
                raise ValueError(
                    f"PushDistribution.{name} must be (lo, hi) with 0 <= lo <= hi, "
                    f"got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, v)
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"PushDistribution.duration_s must be > 0 s, got {self.duration_s}")
        if self.count is not None:
            if int(self.count) != self.count or self.count < 0:
                raise ValueError(f"PushDistribution.count must be an int >= 0, got {self.count}")
            if not np.isfinite(self.window_s[1]):
                raise ValueError("PushDistribution.window_s needs a finite end when count is set")
        elif self.interval_s[0] <= 0:
            raise ValueError("PushDistribution.interval_s must be positive when count is None")

    @classmethod
    def recovery(cls, **overrides) -> PushDistribution:
        """One push per episode, U(250, 500) N for 0.1 s, starting in [1.0, 4.6] s."""
        kw = dict(force_range_n=(250.0, 500.0), duration_s=0.1, count=1, window_s=(1.0, 4.6))
        kw.update(overrides)
        return cls(**kw)

    @classmethod
    def from_env_kwargs(
        cls,
        pushes: PushDistribution | None,
        force_range_n: tuple[float, float] | None,
        duration_s: float,
        interval_s: tuple[float, float],
    ) -> PushDistribution | None:
        """The env's ``pushes=``, or the distribution its ``push_force_range_n=`` shorthand
        means (a push every U(``interval_s``) s); not both."""
        if force_range_n is not None:
            if pushes is not None:
                raise ValueError("give pushes= or push_force_range_n=, not both")
            return cls(force_range_n=force_range_n, duration_s=duration_s, interval_s=interval_s)
        if pushes is not None and not isinstance(pushes, cls):
            raise TypeError(f"pushes must be a PushDistribution or None, got {pushes!r}")
        return pushes

    def draw(self, rng: np.random.Generator, dt_s: float, horizon_s: float) -> PushSchedule:
        """The pushes of one episode of ``horizon_s`` s, starts rounded to ``dt_s``.

        Each push draws its start, then its magnitude, then its direction U(0, 2 pi),
        in that order, so schedules of the same stream agree push by push.
        """
        pushes = []

        def one(start: float) -> None:
            mag = rng.uniform(*self.force_range_n)
            ang = rng.uniform(0.0, 2 * np.pi)
            start = round(start / dt_s) * dt_s
            force = (mag * np.cos(ang), mag * np.sin(ang), 0.0)
            pushes.append(Push(start, force, self.duration_s))

        lo, hi = self.window_s
        if self.count is not None:
            edges = np.linspace(lo, hi, self.count + 1)
            for a, b in zip(edges[:-1], edges[1:], strict=True):
                one(rng.uniform(a, b))
        else:
            t = lo + rng.uniform(*self.interval_s)
            while t < min(hi, horizon_s):
                one(t)
                t += rng.uniform(*self.interval_s)
        return PushSchedule(pushes)
