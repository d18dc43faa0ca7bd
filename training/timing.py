"""`StepTimingTask`: step timing as a fifth action component of the footstep + ankle task.

A `FootstepAnkleTask` walks on the plan's clock. This wrapper adds one action
component ``u`` in [-1, 1] that sets the clock's rate: every control step the
gait's clock advances ``dt (1 + rate_scale u)`` against the env's ``dt``, so the
plan runs ahead (steps come sooner and quicker) or falls behind (a stance lasts
longer). The lead ``plan_lead_s`` is held within ``max_lead_s``; the task turns it
into joint targets (`training.actions.FootstepAnkleTask.plan_lead_s`). With ``u = 0``
throughout the lead stays 0 and the walk is the task's, bit for bit.

Observation: the task's, with the lead (1, s) appended; the task's slices keep
their places, so controller (b) acts in it unchanged. ``info["plan_lead_s"]`` is
the lead after the step. What stays on the env's clock: the task's support-phase
one-hot, its ``q - q_plan`` (against the reference at env time: a 0.2 s lead reads
0.3-0.4 rad there in a swing) and its reward's CoM term; a policy trained on this
action would need them at plan time. The velocity feed-forward of the re-timed
targets is the plan's (not scaled by the rate), and the re-timing's joint offsets
(up to 0.38 rad at a 0.2 s lead) share the residual's 0.5 rad range with the footstep
and ankle offsets, clipped without a report. A lead, once taken, stays until a rate
of the other sign takes it back.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from training.actions import checked_action
from training.controllers import _task


class StepTimingTask(gym.Wrapper):
    """Step timing on top of the footstep + ankle task (module docstring).

    Args:
        env: a task env (`training.envs.make_env`).
        rate_scale: clock-rate change per unit action (0.5: rates 0.5-1.5).
        max_lead_s: bound on how far the gait's clock may run ahead or behind [s].
    """

    def __init__(self, env: gym.Env, rate_scale: float = 0.5, max_lead_s: float = 0.2) -> None:
        super().__init__(env)
        if not 0.0 < rate_scale < 1.0:
            raise ValueError(f"rate_scale must be in (0, 1), got {rate_scale}")
        if not max_lead_s > 0.0:
            raise ValueError(f"max_lead_s must be positive, got {max_lead_s}")
        self._task = _task(env)
        self.rate_scale, self.max_lead_s = float(rate_scale), float(max_lead_s)
        inner = env.unwrapped
        self._dt = inner.n_substeps * inner.robot.timestep_s
        n = env.observation_space.shape[0]
        self.observation_space = spaces.Box(-np.inf, np.inf, (n + 1,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (5,), dtype=np.float32)
        self.observation_structure = dict(self._task.observation_structure)
        self.observation_structure["plan_lead"] = slice(n, n + 1)

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        return np.append(obs, np.float32(self._task.plan_lead_s)).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self._obs(obs), info

    def step(self, action):
        a = checked_action(action, 5)
        u = float(np.clip(a[4], -1.0, 1.0))
        if u != 0.0:
            lead = self._task.plan_lead_s + self._dt * self.rate_scale * u
            self._task.plan_lead_s = float(np.clip(lead, -self.max_lead_s, self.max_lead_s))
        obs, reward, terminated, truncated, info = self.env.step(a[:4])
        info["plan_lead_s"] = self._task.plan_lead_s
        return self._obs(obs), reward, terminated, truncated, info
