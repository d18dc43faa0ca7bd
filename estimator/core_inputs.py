"""The compiled core's inputs checked and shaped in Python (``compiled.py``): what
the compiled code cannot check for itself without reading out of bounds."""

from __future__ import annotations

import numpy as np

from .errors import ShapeError

_F64 = np.dtype(np.float64)


def rows(name: str, value, width: int, k: int | None = None) -> np.ndarray:
    """``value`` as a C-contiguous float (k, width) array, else ShapeError naming it."""
    a = value if type(value) is np.ndarray and value.dtype is _F64 else np.asarray(
        value, dtype=np.float64)  # fmt: skip
    shape = a.shape
    if len(shape) != 2 or shape[1] != width or (k is not None and shape[0] != k):
        raise ShapeError(name, ("k" if k is None else k, width), shape)
    return a if a.flags.c_contiguous else a.copy()


def check_lengths(sample) -> None:
    """ShapeError for the sample array (changed after the `Sample` checked it) whose
    length differs from what the core reads."""
    n = sample.joint_pos.shape[0]
    for name, want in (("accelerometer", 3), ("gyro", 3), ("joint_vel", n),
                       ("joint_effort", n), ("orientation", 4)):  # fmt: skip
        v = getattr(sample, name)
        if v is not None and v.size != want:
            raise ShapeError(name, (want,), v.shape)
    raise ShapeError("sample", "consistent array lengths", "inconsistent")  # pragma: no cover
