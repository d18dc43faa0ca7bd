"""Helpers of the copy tests: fork an env by pickle or deepcopy, compare the futures.

`fork_and_compare` is the check Gymnasium's own env tests make
(``pickle.loads(pickle.dumps(env))``, then the same calls on both, compared with
`gymnasium.utils.env_checker.data_equivalence`), made stricter: exact comparison,
forked mid-episode as well as before the first reset, over many steps.
`array_aliases` lists which arrays reachable from an object share memory, so a test
can check that a copy has the same views as its original (a view that comes back as
an independent array is how a copy silently diverges).
"""

from __future__ import annotations

import copy
import pickle
import types
from collections import deque

import mujoco
import numpy as np
from gymnasium.utils.env_checker import data_equivalence

COPIERS = {
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "deepcopy": copy.deepcopy,
}


def bits(x):
    """``x`` with every float array and float as its bytes: exact comparison, and a NaN
    equal to the same NaN (``data_equivalence(exact=True)`` says NaN != NaN)."""
    if isinstance(x, dict):
        return {k: bits(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(bits(v) for v in x)
    if isinstance(x, np.ndarray) and x.dtype != object:
        return (x.dtype.str, x.shape, np.ascontiguousarray(x).tobytes())
    if isinstance(x, (float, np.floating)):
        return np.float64(x).tobytes()
    return x


def same_step(a: tuple, b: tuple) -> bool:
    """Two ``step`` (or ``reset``) results bit-identical, infos included."""
    return data_equivalence(bits(a), bits(b), exact=True)


def actions(env, n: int, seed: int = 0, scale: float = 0.3) -> list[np.ndarray]:
    """``n`` reproducible actions, uniform in ``scale`` times the action box."""
    space = env.action_space
    rng = np.random.default_rng(seed)
    return [(scale * rng.uniform(space.low, space.high)).astype(space.dtype) for _ in range(n)]


def fork_and_compare(env, how: str, warmup_steps: int, steps: int, seed: int = 7):
    """Reset with ``seed``, step ``warmup_steps``, copy by ``how`` ("pickle",
    "deepcopy"; "fresh": copy before the first reset, then reset both), step both with
    the same actions ``steps`` more times.

    Returns:
        (copy, index of the first differing step or None, number of steps compared).
    """
    acts = actions(env, warmup_steps + steps, seed)
    if how == "fresh":
        other = COPIERS["pickle"](env)
        if not same_step(env.reset(seed=seed), other.reset(seed=seed)):
            return other, -1, 0
        warmup_steps = 0
    else:
        env.reset(seed=seed)
        for a in acts[:warmup_steps]:
            _, _, term, trunc, _ = env.step(a)
            assert not (term or trunc), "the warm-up ended the episode"
        other = COPIERS[how](env)
    for k, a in enumerate(acts[warmup_steps : warmup_steps + steps]):
        mine, theirs = env.step(a), other.step(a)
        if not same_step(mine, theirs):
            return other, k, k + 1
        if mine[2] or mine[3]:
            return other, None, k + 1
    return other, None, steps


_SKIP = (types.ModuleType, types.FunctionType, types.BuiltinFunctionType, type, str, bytes)


def _mujoco_arrays(obj) -> list[tuple[str, np.ndarray]]:
    out = []
    for name in dir(obj):
        if name.startswith("_"):
            continue
        try:
            value = getattr(obj, name)
        except Exception:  # noqa: BLE001 - some attributes need arguments or a context
            continue
        if isinstance(value, np.ndarray):
            out.append((name, value))
    return out


def reachable_arrays(root) -> list[tuple[str, np.ndarray]]:
    """(path, array) of every numpy array reachable from ``root`` through attributes,
    dicts, lists, tuples and deques, MjData/MjModel buffers included; an array at every
    path it is reached by, any other object once, in a deterministic order."""
    found: list[tuple[str, np.ndarray]] = []
    seen: set[int] = set()
    stack = [("root", root)]
    while stack:
        path, x = stack.pop()
        if isinstance(x, np.ndarray):  # every path to an array counts
            found.append((path, x))
            continue
        if id(x) in seen or isinstance(x, _SKIP) or x is None:
            continue
        seen.add(id(x))
        if isinstance(x, (mujoco.MjData, mujoco.MjModel)):
            found += [(f"{path}.{n}", a) for n, a in _mujoco_arrays(x)]
        elif isinstance(x, dict):
            stack += [(f"{path}[{k!r}]", v) for k, v in reversed(list(x.items()))]
        elif isinstance(x, (list, tuple, deque)):
            stack += [(f"{path}[{i}]", v) for i, v in reversed(list(enumerate(x)))]
        elif hasattr(x, "__dict__"):
            stack += [(f"{path}.{k}", v) for k, v in reversed(list(vars(x).items()))]
    return found


def array_aliases(root) -> set[tuple[str, str]]:
    """Pairs of paths (see `reachable_arrays`) whose arrays share memory: views, and one
    array object held in two places (MjData hands out the same object every time)."""
    arrays = [(p, a) for p, a in reachable_arrays(root) if a.size > 0]
    bounds = sorted((np.lib.array_utils.byte_bounds(a), i) for i, (_, a) in enumerate(arrays))
    pairs: set[tuple[str, str]] = set()
    open_: list[tuple[int, int]] = []  # (end, index) of intervals still open
    for (start, end), i in bounds:
        open_ = [(e, j) for e, j in open_ if e > start]
        for _, j in open_:
            a, b = arrays[i][1], arrays[j][1]
            if a is b or np.shares_memory(a, b):
                pairs.add(tuple(sorted((arrays[i][0], arrays[j][0]))))
        open_.append((end, i))
    return pairs
