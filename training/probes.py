"""Privileged probes: what simple rules that *know* the robot's state add to controller (b).

A residual policy can only beat (b) if the task's action (footstep x, y; stance
ankle pitch, roll) holds a better recovery than (b)'s. `StateProbe` asks that
question with the simulator's own state instead of a learnt policy: (b)'s
action plus a fixed linear rule on the true capture-point error, the quantity
the textbook recoveries use (Pratt et al., capture point; Kajita et al., ZMP
control). A probe is not a controller a robot can run (it reads simulator
truth, `training.residual.privileged_features`); it is a diagnosis of the
action space. If no gain of any probe falls less often than (b), the residual
policies' failure to beat (b) is at least partly the task's, not only the
learner's.

Rules (``e`` = the true capture-point error against the plan, world x, y [m];
``e_v`` = its velocity part (v - v_plan) / omega [m]; ``k`` the gain):

- ``"step-cp"``: footstep shift = ``k e`` (the swing foot lands ``k`` times
  nearer the capture point), (b)'s ankle offsets unchanged;
- ``"step-velocity"``: footstep shift = ``k e_v`` (the position part is already
  carried by a position-controlled leg: its foot lands relative to the trunk);
- ``"ankle-cp"``: (b)'s ankle offsets plus ``k (e_x, -e_y)`` rad per m (pitch
  moves +x, roll +y down: the signs of `training.controllers.CopFeedbackStabiliser`);
- ``"timing-side"`` (in a `training.timing.StepTimingTask` env): (b)'s action with the
  gait clock's rate ``u = k s e_y / 0.05 m``, ``s`` = +1 while the left foot swings
  (it is on the +y side), -1 while the right one does, 0 in double support: k > 0
  hurries the step when the error points toward the swinging foot, k < 0 delays it.
  The error is taken against the re-timed plan (at plan time, its velocity times the
  clock's rate), the plan the walker then follows.
- ``"trunk-cp"`` (in a `training.hip.TrunkTiltTask` env): (b)'s action on the legs'
  frame (`training.hip.legs_frame`) with the trunk's commanded tilt
  ``k (e_x, -e_y)`` rad per m (pitch, roll): k > 0 leans the trunk toward the error
  (the way the push went), k < 0 away from it.

Every action is clipped to the task's range, as a policy's would be.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from training.controllers import ImuAnkleStabiliser, _task
from training.residual import privileged_features

PROBES = ("step-cp", "step-velocity", "ankle-cp", "timing-side", "trunk-cp")
ACTION_SIZE = {"timing-side": 5, "trunk-cp": 6}
"""The probes that need a wider action than the task's 4, and its size."""
TIMING_ERROR_SCALE_M = 0.05
"""Capture-point error [m] that asks ``timing-side`` for a full-scale rate (gain 1)."""
"""Names of the probe rules (module docstring)."""


class StateProbe(ImuAnkleStabiliser):
    """Controller (b) plus a privileged linear rule (module docstring).

    Args:
        env: the task env it acts in (`training.envs.make_env`, ``gravity_source="imu"``).
        rule: one of `PROBES`.
        gain: ``k``: footstep metres per metre of error (``step-*``) or ankle radians
            per metre (``ankle-cp``). 0 is (b) exactly.
        kp, kd_s: (b)'s gains.
    """

    def __init__(
        self, env: gym.Env, rule: str, gain: float, kp: float = 1.0, kd_s: float = 0.1
    ) -> None:
        super().__init__(env, kp, kd_s)
        if rule not in PROBES:
            raise ValueError(f"rule must be one of {PROBES}, got {rule!r}")
        if not np.isfinite(gain):
            raise ValueError(f"gain must be finite, got {gain}")
        task = _task(env)
        self._timed = env.action_space.shape == (5,)
        self._hip = env.action_space.shape == (6,)
        size = ACTION_SIZE.get(rule, 4)
        if env.action_space.shape != (size,):
            raise ValueError(
                f"rule {rule!r} needs an env with a {size}-dim action (timing-side: "
                "training.timing.StepTimingTask, trunk-cp: training.hip.TrunkTiltTask, "
                f"others the task's own), got {env.action_space.shape}"
            )
        self._structure = env.get_wrapper_attr("observation_structure")
        self._task = task
        self._env = env
        self.footstep_scale_m = task.footstep_scale_m
        self.rule = rule
        self.params.update(gain=float(gain))
        self._after_step = False
        self._last_rate = 0.0  # the clock-rate action of the last call (timing-side)

    def reset(self) -> None:
        """The next call follows a reset (no step's truth to read yet)."""
        self._after_step = False
        self._last_rate = 0.0

    def capture_error(self) -> tuple[np.ndarray, np.ndarray]:
        """(e, e_v): the true capture-point error and its velocity part, world (x, y) [m],
        against the plan the walker follows (at plan time in a re-timed walk)."""
        lead, rate = 0.0, 1.0
        if self._timed:
            lead = self._task.plan_lead_s
            rate = 1.0 + self._env.get_wrapper_attr("rate_scale") * self._last_rate
        priv = privileged_features(self._env, self._after_step, lead, rate)
        com_err, cp_err = priv[0:2], priv[2:4]
        return cp_err, cp_err - com_err

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        e, e_v = self.capture_error()
        self._after_step = True
        k = self.params["gain"]
        if self._timed:  # (b) on the task's observation, the plan lead appended last
            a = np.zeros(5, dtype=np.float32)
            a[:4] = self.action(self.tilt_offsets(obs[:-1]))
            inner = self._task.unwrapped
            swing = self._task.swing_foot(inner.plan.index(inner.time_s + self._task.plan_lead_s))
            side = 0.0 if swing < 0 else (1.0 if swing == 1 else -1.0)
            a[4] = np.clip(k * side * e[1] / TIMING_ERROR_SCALE_M, -1.0, 1.0)
            self._last_rate = float(a[4])
            return a
        if self._hip:  # (b) on the legs' frame, the trunk leaning k (e_x, -e_y)
            from training.hip import legs_frame

            a = np.zeros(6, dtype=np.float32)
            a[:4] = self.action(self.tilt_offsets(legs_frame(obs, self._structure)))
            tilt = k * np.array([e[0], -e[1]]) / self._env.get_wrapper_attr("tilt_scale_rad")
            a[4:6] = np.clip(tilt, -1.0, 1.0)
            return a
        offsets = self.tilt_offsets(obs)
        if self.rule == "ankle-cp":
            offsets = offsets + k * np.array([e[0], -e[1]])
        a = self.action(offsets)
        if self.rule != "ankle-cp":
            shift = k * (e if self.rule == "step-cp" else e_v)
            a[0:2] = np.clip(shift / self.footstep_scale_m, -1.0, 1.0)
        return a
