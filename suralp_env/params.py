"""Array-valued fields of the frozen parameter dataclasses, normalised on construction.

Users pass numpy arrays and lists (``RobotParams(contact_points_in_foot=np.array(...))``);
a frozen dataclass must hold hashable, comparable values (``gym.make`` caches on them,
``==`` compares them), so each such field is turned into nested tuples of floats of a
declared shape, and a wrong shape or value is reported with the field's name.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

Shape = tuple[int | None, ...]
"""Expected shape: an int per fixed axis, None for an axis of any length >= 1."""


def check_ranges(**ranges: tuple[float, float] | None) -> None:
    """Raise a ValueError naming the first keyword that is neither None nor (lo, hi)
    with 0 <= lo <= hi."""
    for name, value in ranges.items():
        if value is not None and not (len(value) == 2 and 0 <= value[0] <= value[1]):
            raise ValueError(f"{name} must be (lo, hi) with 0 <= lo <= hi, got {value}")


def describe(shape: Shape) -> str:
    """What a value of ``shape`` is: "a scalar", or "of shape (n, 2)"-style text."""
    if not shape:
        return "a scalar"
    dims = ["n" if s is None else str(s) for s in shape]
    return "of shape (" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"


def float_field(owner: str, name: str, value: Any, shape: Shape, finite: bool = True) -> Any:
    """``value`` as a float (shape ``()``) or nested tuples of floats of ``shape``.

    Args:
        owner, name: class and field, for the error message.
        value: a number, sequence or numpy array.
        shape: the expected shape (see `Shape`).
        finite: also reject NaN and inf.

    Raises:
        ValueError: naming ``owner.name``, the expected shape and what was given.
    """
    where = f"{owner}.{name}"
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where} must be numbers, {describe(shape)}, got {value!r}") from exc
    ok = a.ndim == len(shape) and all(
        (n >= 1) if s is None else (n == s) for s, n in zip(shape, a.shape, strict=True)
    )
    if not ok:
        raise ValueError(f"{where} must be {describe(shape)}, got shape {a.shape}")
    if finite and not np.isfinite(a).all():
        raise ValueError(f"{where} must be finite, got {a.tolist()}")
    return float(a) if a.ndim == 0 else _tuples(a.tolist())


def normalise_fields(obj: Any, shapes: Mapping[str, Shape], finite: bool = True) -> None:
    """Replace each named field of the frozen dataclass ``obj`` by `float_field`'s value."""
    owner = type(obj).__name__
    for name, shape in shapes.items():
        value = float_field(owner, name, getattr(obj, name), shape, finite)
        object.__setattr__(obj, name, value)


def _tuples(x: Any) -> Any:
    return tuple(_tuples(v) for v in x) if isinstance(x, list) else x
