"""Exception and warning hierarchy of the estimator.

Every error raised on bad user input derives from :class:`EstimatorError`, itself a
``ValueError``, so callers can catch either. Solver failures inside ``update`` are
never raised: they produce ``found=False`` and an :class:`EstimatorWarning`.
"""

from __future__ import annotations

from collections.abc import Sequence


class EstimatorError(ValueError):
    """Base class of every error the estimator raises on bad input."""


class ShapeError(EstimatorError):
    """An array has the wrong shape; the message names the expected and actual shapes."""

    def __init__(self, name: str, expected: Sequence[int | str], actual: Sequence[int]) -> None:
        self.name = name
        self.expected = tuple(expected)
        self.actual = tuple(actual)
        super().__init__(f"{name}: expected shape {self.expected}, got {self.actual}")


class MissingInputError(EstimatorError):
    """A sample lacks a field the configuration needs (e.g. ``joint_effort`` for
    ``effort-aware``): the caller's mistake, raised rather than held as a glitch."""


class ConfigError(EstimatorError):
    """An invalid configuration value, model element name, or robot description."""


class EstimatorWarning(UserWarning):
    """Warned (not raised) when a QP fails inside ``update``; the estimate is held."""
