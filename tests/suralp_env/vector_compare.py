"""Helpers of the vector-env tests: bit-for-bit comparison and seeded action streams."""

from __future__ import annotations

import numpy as np


def assert_identical(a, b, where: str = "") -> None:
    """``a`` and ``b`` equal bit for bit: same types, dtypes, shapes, keys (in order), values."""
    assert type(a) is type(b), f"{where}: {type(a)} vs {type(b)}"
    if isinstance(a, dict):
        assert list(a) == list(b), f"{where}: keys {list(a)} vs {list(b)}"
        for k in a:
            assert_identical(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), f"{where}: length {len(a)} vs {len(b)}"
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_identical(x, y, f"{where}[{k}]")
    elif isinstance(a, np.ndarray):
        same = a.dtype == b.dtype and a.shape == b.shape
        assert same, f"{where}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
        if a.dtype == object:
            for k, (x, y) in enumerate(zip(a.ravel(), b.ravel(), strict=True)):
                assert_identical(x, y, f"{where}[{k}]")
        else:
            assert a.tobytes() == b.tobytes(), f"{where}: values differ"
    elif isinstance(a, float | np.floating):
        assert np.float64(a).tobytes() == np.float64(b).tobytes(), f"{where}: {a!r} vs {b!r}"
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


def action_stream(n_envs: int, steps: int, seed: int = 0, dtype=np.float32) -> np.ndarray:
    """(steps, n_envs, 12) actions uniform in [-1, 1]: absolute-mode walks that fall."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (steps, n_envs, 12)).astype(dtype)
