"""Comparing the state of two training runs (their checkpoints, their envs' futures)."""

from __future__ import annotations

import numpy as np
import torch


def same(a, b) -> bool:
    """Deep equality of checkpoint values: tensors, arrays (dtype too), generators' states,
    objects by their attributes."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.random.Generator):
        return a.bit_generator.state == b.bit_generator.state
    if isinstance(a, torch.Tensor):
        return torch.equal(a, b)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    if hasattr(a, "__dict__") and not isinstance(a, type):
        return same(vars(a), vars(b))
    return a == b


def same_futures(pickled_a: bytes, pickled_b: bytes, steps: int = 40) -> None:
    """Two pickled training vec envs: same state and the same next ``steps`` steps
    (their Monitors' wall-clock times aside, the only thing that may differ)."""
    import pickle

    va, vb = pickle.loads(pickled_a), pickle.loads(pickled_b)
    for ea, eb in zip(va.envs, vb.envs, strict=True):
        assert np.array_equal(ea.unwrapped.data.qpos, eb.unwrapped.data.qpos)
        assert np.array_equal(ea.unwrapped.data.qvel, eb.unwrapped.data.qvel)
        assert ea.episode_returns == eb.episode_returns and ea.rewards == eb.rewards
        for a in np.random.default_rng(0).uniform(-1, 1, (steps, 4)).astype(np.float32):
            ra, rb = ea.step(a), eb.step(a)
            assert np.array_equal(ra[0], rb[0]) and ra[1:4] == rb[1:4]
            if ra[2] or ra[3]:
                assert np.array_equal(ea.reset()[0], eb.reset()[0])
