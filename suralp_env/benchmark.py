"""Throughput ratios of envs that hold on a shared machine: interleaved paired blocks.

A ratio of two envs' steps/s taken from two long runs one after the other carries
whatever the machine did in between (on this 2-core VM one env's rate swung from
3083 to 4609 steps/s across runs). `paired_blocks` times the envs in many short
blocks instead, one block of each env per round, the order rotating from round to
round, so a slow spell falls on neighbouring blocks of both; the ratio is then
taken per round and summarised by its median and interquartile range
(`ratio_summary`): one run gives a figure and says how far to trust it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import gymnasium as gym
import numpy as np

CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.thread_time}
"""``wall``: elapsed time; ``cpu``: this thread's CPU time (leaves out the time other
processes hold the core; blind to waits, so only for single-process envs)."""


class _Stepper:
    """One env under zero action, timed inside ``step()`` only (resets excluded)."""

    def __init__(self, env: gym.Env, seed: int, now: Callable[[], float], warmup: int) -> None:
        self.env, self.now = env, now
        env.reset(seed=seed)
        self.action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        self.block(warmup)

    def block(self, steps: int) -> float:
        """Seconds spent in ``steps`` calls of ``step()``."""
        env, action, now = self.env, self.action, self.now
        spent = 0.0
        for _ in range(steps):
            t0 = now()
            _, _, terminated, truncated, _ = env.step(action)
            spent += now() - t0
            if terminated or truncated:
                env.reset()
        return spent


def paired_blocks(
    envs: dict[str, gym.Env], blocks: int, steps: int, clock: str = "wall", seed: int = 0,
    warmup: int = 20,
) -> dict[str, np.ndarray]:  # fmt: skip
    """Steps/s of each env in each of ``blocks`` rounds of ``steps`` steps.

    Args:
        envs: name -> env (stepped with zero action; closed afterwards).
        blocks: rounds; in each every env runs one block, in an order rotated by one
            place per round.
        steps: steps per block.
        clock: a key of `CLOCKS`.
        seed: seed of each env's first reset; warmup: untimed steps first.

    Returns:
        name -> (blocks,) steps/s, round by round.
    """
    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {sorted(CLOCKS)}, got {clock!r}")
    if blocks < 1 or steps < 1:
        raise ValueError(f"blocks and steps must be >= 1, got {blocks} and {steps}")
    now = CLOCKS[clock]
    names = list(envs)
    steppers = {name: _Stepper(envs[name], seed, now, warmup) for name in names}
    out = {name: np.empty(blocks) for name in names}
    for b in range(blocks):
        k = b % len(names)
        for name in names[k:] + names[:k]:
            out[name][b] = steps / steppers[name].block(steps)
    for env in envs.values():
        env.close()
    return out


class RatioSummary(NamedTuple):
    """Per-round ratios of two envs' steps/s: median and quartiles, rounds."""

    median: float
    q25: float
    q75: float
    blocks: int

    def __str__(self) -> str:
        return (f"{self.median:.2f} (interquartile range {self.q25:.2f}-{self.q75:.2f} over "
                f"{self.blocks} paired blocks)")  # fmt: skip


def ratio_summary(a: np.ndarray, b: np.ndarray) -> RatioSummary:
    """Summary of the per-round ratios ``a / b`` of two `paired_blocks` rows."""
    r = np.asarray(a) / np.asarray(b)
    q25, med, q75 = np.percentile(r, [25, 50, 75])
    return RatioSummary(float(med), float(q25), float(q75), len(r))
