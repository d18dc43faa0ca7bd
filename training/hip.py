"""`TrunkTiltTask`: the hip strategy as two more action components of the footstep + ankle task.

Push recovery has three levers: the ankle (the stance foot's torque moves the ZMP
within the sole), the step (a new support), and the hip (turning the trunk
changes the angular momentum about the CoM, which moves the ZMP beyond what the
ankle can while the trunk accelerates). The task's action holds the first two;
this wrapper adds the third: components ``a[4:6]`` in [-1, 1] tilt the trunk's
commanded orientation by ``tilt_scale_rad * y`` (pitch, roll), ``y`` their
low-passed value (``y += alpha (a - y)`` every control step, as the task filters its
own). The legs' IK turns the hips with the trunk about its origin and keeps the
feet where the task puts them (`training.actions.FootstepAnkleTask.trunk_tilt_rad`).
With ``a[4:6] = 0`` throughout the walk is the task's, bit for bit.

How hard the lever is: at the default filter (time constant ~40 ms) a held full-scale
command is violent. From standing, the support force swings between 0 and 3.3 (pitch)
or 4.9 (roll) times the weight within milliseconds and the CoP reaches the sole's edges
(`python -m training.tools.rl_hip_lever`); held, a 0.15 rad pitch moves the whole CoM
1.56 cm forward in the kinematics alone (the trunk's CoM 0.17 sin(tilt) = 2.54 cm,
tested). The lever's authority is that of the trunk's acceleration, its cost how easily
it shakes the stance.

Observation: the task's (the env's, if it already extends the task's, e.g. nothing
else here), with the filtered tilt (2, rad) and its rate over the last control step
(2, rad/s) appended, in that order; the task's slices keep their places.
``info["trunk_tilt_rad"]`` is the commanded tilt after the step. The task's reward is
unchanged: its ``action`` term takes the four task components only, its ``upright`` term
(the simulated trunk's tilt) is what a tilt costs.

A controller that reads the trunk's tilt from the IMU (controller (b)) would take a
commanded tilt for a lean and answer it through the ankle. `TiltCompensated` hands
it the observation of the legs' frame instead: gravity turned by the commanded tilt
and the gyro less the commanded rate, both from the appended slices, so that (b)
acts on the lean the walker did not ask for. Its ankle answer to an unasked lean is
then the same as without the wrapper. The commanded rate leads the trunk's actual
rate (the servos lag), so on every change of the command (b) reads a short spurious
lean rate against it (up to the ankle's full range for a step of 0.5 in the action); a
model of the servo lag would remove it. The gyro correction is the small-angle one,
(roll rate, pitch rate, 0); the exact body rate of R = Ry(p) Rx(r) is (r', p' cos r,
-p' sin r), ~1% apart at 0.15 rad.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from training.actions import checked_action, tilt_rotation
from training.controllers import _task


class TrunkTiltTask(gym.Wrapper):
    """The hip strategy on top of the footstep + ankle task (module docstring).

    Args:
        env: a task env (`training.envs.make_env`).
        tilt_scale_rad: commanded trunk tilt per unit action [rad].
        tilt_filter_alpha: low-pass coefficient per control step, in (0, 1].
    """

    def __init__(
        self, env: gym.Env, tilt_scale_rad: float = 0.15, tilt_filter_alpha: float = 0.25
    ) -> None:
        super().__init__(env)
        if not 0.0 < tilt_scale_rad <= 0.5:
            raise ValueError(f"tilt_scale_rad must be in (0, 0.5] rad, got {tilt_scale_rad}")
        if not 0.0 < tilt_filter_alpha <= 1.0:
            raise ValueError(f"tilt_filter_alpha must be in (0, 1], got {tilt_filter_alpha}")
        if env.action_space.shape != (4,):
            raise ValueError(
                f"TrunkTiltTask wraps the 4-dim task action, got {env.action_space.shape}"
            )
        self._task = _task(env)
        self.tilt_scale_rad = float(tilt_scale_rad)
        self.alpha = float(tilt_filter_alpha)
        inner = env.unwrapped
        self._dt = inner.n_substeps * inner.robot.timestep_s
        n = env.observation_space.shape[0]
        self.observation_space = spaces.Box(-np.inf, np.inf, (n + 4,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), dtype=np.float32)
        self.observation_structure = dict(self._task.observation_structure)
        self.observation_structure["trunk_tilt"] = slice(n, n + 2)
        self.observation_structure["trunk_tilt_rate"] = slice(n + 2, n + 4)
        self._filtered = np.zeros(2)
        self._rate = np.zeros(2)

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self.tilt_scale_rad * self._filtered, self._rate]).astype(
            np.float32
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._filtered = np.zeros(2)
        self._rate = np.zeros(2)
        return self._obs(obs), info

    def step(self, action):
        a = checked_action(action, 6)
        u = np.clip(a[4:6], -1.0, 1.0)
        before = self.tilt_scale_rad * self._filtered
        if u.any() or self._filtered.any():
            self._filtered = self._filtered + self.alpha * (u - self._filtered)
        tilt = self.tilt_scale_rad * self._filtered
        self._rate = (tilt - before) / self._dt
        self._task.trunk_tilt_rad = tilt
        obs, reward, terminated, truncated, info = self.env.step(a[:4])
        info["trunk_tilt_rad"] = tilt.copy()
        return self._obs(obs), reward, terminated, truncated, info


def legs_frame(obs: np.ndarray, structure: dict[str, slice]) -> np.ndarray:
    """The task's part of a `TrunkTiltTask` observation, gravity and gyro in the legs' frame.

    Args:
        obs: (n,) the observation (its ``trunk_tilt`` [rad] and ``trunk_tilt_rate``
            [rad/s] slices the commanded (pitch, roll) and their rate).
        structure: the env's ``observation_structure``.

    Returns:
        (trunk_tilt.start,) float32: the task's observation with ``gravity`` turned by the
        commanded tilt (R_cmd g_b: upright when the trunk is at its command) and ``gyro``
        less the commanded rate (roll rate about x, pitch rate about y).
    """
    n = structure["trunk_tilt"].start
    size = structure["trunk_tilt_rate"].stop
    if np.shape(obs) != (size,):
        raise ValueError(
            f"obs must be a TrunkTiltTask observation of shape ({size},), got {np.shape(obs)}"
        )
    o = np.array(obs[:n], dtype=np.float64)
    tilt = np.asarray(obs[structure["trunk_tilt"]], dtype=np.float64)
    rate = np.asarray(obs[structure["trunk_tilt_rate"]], dtype=np.float64)
    if tilt.any() or rate.any():
        g, w = structure["gravity"], structure["gyro"]
        o[g] = tilt_rotation(tilt) @ o[g]
        o[w] = o[w] - np.array([rate[1], rate[0], 0.0])
    return o.astype(np.float32)


class TiltCompensated:
    """A 4-dim task controller fed the legs' frame in a `TrunkTiltTask` env; its action
    padded to 6 (the tilt components at 0). See the module docstring.

    Args:
        controller: a controller of the task's observation (e.g. `ImuAnkleStabiliser`).
        env: the `TrunkTiltTask` env it acts in (read once, for the slices).
    """

    def __init__(self, controller: Callable[[np.ndarray], np.ndarray], env: gym.Env) -> None:
        s = env.get_wrapper_attr("observation_structure")
        if "trunk_tilt" not in s:
            raise ValueError("TiltCompensated acts in a TrunkTiltTask env (no trunk_tilt slice)")
        self.base = controller
        self.params = getattr(controller, "params", {})
        self._structure = dict(s)

    def reset(self) -> None:
        """Reset the wrapped controller."""
        self.base.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        base = np.asarray(self.base(legs_frame(obs, self._structure)), dtype=np.float32).ravel()
        if base.shape != (4,):
            raise ValueError(f"the base controller must return the task's 4 components, "
                             f"got {base.shape}")  # fmt: skip
        a = np.zeros(6, dtype=np.float32)
        a[:4] = base
        return a
