"""Step info by level: what a step reports in ``info``, where the 1 kHz arrays live.

An env step covers ``control_substeps`` 1 kHz samples. Their arrays (raw
sensors, the plan, the ground truth: ~11 KB a step) are what the estimator,
the simulated load cells and the accuracy and fault wrappers consume, but not
what a policy, a logger or a vector env needs, and every byte of ``info``
crosses the process boundary of `AsyncVectorEnv` / `SubprocVecEnv` (a pickle
round trip per step) and is merged key by key by Gymnasium's vector envs. So:

- ``info_level="step"`` (default): ``info`` holds one value per step (reward
  terms, flags, time, the last substep's true corner forces and CoP, the push);
- ``info_level="substeps"``: ``info`` also holds every per-substep array
  (`SUBSTEP_KEYS` of the env, plus those the wrappers publish), as before.

At both levels the last step's per-substep arrays are in `substeps(env)`, a
dict with the keys (and the same arrays) ``info`` has at level ``"substeps"``.
Wrappers that need them read them there, inside the process that steps the
env, and add their own per-substep arrays with `publish_substeps`, so they work
unchanged inside vector-env workers while only step-level values cross.
`StepLevelInfo` drops the per-substep keys from the top of a stack whose own
wrappers read them from ``info`` (e.g. the training task at level "substeps").
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

INFO_LEVELS = ("step", "substeps")
"""Values of ``SuralpWalkEnv(info_level=...)``."""

SUBSTEP_KEYS = ("sensors", "planned_contact", "planned_phase", "truth")
"""The env's per-substep info keys (shapes and units in ``docs/env.md``)."""


def substeps(env: gym.Env) -> dict[str, Any]:
    """The last step's per-substep arrays of ``env`` (any wrapper of a `SuralpWalkEnv`).

    Keys: `SUBSTEP_KEYS` and those published by wrappers (e.g.
    ``estimated_corner_forces_substeps``, ``sensed_corner_forces``); empty after
    `reset` and after a diverged step. A new dict every step: a reference kept
    from one step is not overwritten by the next.
    """
    return env.unwrapped.substeps


def publish_substeps(env: gym.Env, info: dict, **arrays: Any) -> None:
    """Add a wrapper's per-substep ``arrays`` to `substeps` (and to ``info`` at level
    ``"substeps"``) for the wrappers above it."""
    inner = env.unwrapped
    inner.substeps.update(arrays)
    if inner.info_level == "substeps":
        info.update(arrays)


class StepLevelInfo(gym.Wrapper):
    """Removes the per-substep keys (those of `substeps`) from each step's ``info``.

    For the top of a stack built at ``info_level="substeps"`` because a wrapper
    in it reads the arrays from ``info``: what leaves the stack (and crosses a
    vector env's process boundary) is then step-level info only.
    """

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        for key in substeps(self.env):
            info.pop(key, None)
        return obs, reward, terminated, truncated, info
