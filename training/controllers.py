"""Deterministic push-recovery controllers: the yardstick the policies are measured by.

Each controller is a policy of the `FootstepAnkleTask` (observation in, 4-dim
footstep + ankle action out), built from the task env it will act in, and uses
only what that observation holds: what a real robot has. None moves the feet;
all act through the stance ankle(s), where the task blends its ankle offsets in
by planned contact.

- `ZeroAction`: the scripted walker alone (arm (a)).
- `ImuAnkleStabiliser` (arm (b)): ankle offsets against the trunk tilt,
  ``offset = kp (tilt + kd tilt_rate)`` in pitch and roll, clipped to the task's
  ankle range. Tilt comes from the task's Mahony filter run on every 1 kHz IMU
  sample (``gravity_source="imu"``, required), its rate from the gyro.
- `CopFeedbackStabiliser` (arm (c)): (b) plus ZMP feedback from the condition's
  force features, in the manner of a ZMP damping stabiliser (Kajita et al.):
  the whole-robot ZMP measured from the corner forces (each foot's CoP placed at
  its planned position, weighted by its normal force), low-passed, minus the
  plan's ZMP reference, adds ``kz (e_x, -e_y)`` to the (pitch, roll) offsets.
  Pitch rotates about +y (moves +x down), roll about +x (moves +y up), so a lean
  or an error toward +x maps to +pitch and one toward +y to -roll.

Tilt conventions: with g_b the unit gravity direction in trunk axes (the task's
``gravity`` slice), pitch = atan2(g_b,x, -g_b,z) (> 0: leaning forward) and
roll = atan2(-g_b,y, -g_b,z) (> 0: leaning right); their rates are the gyro's
y and x components (the IMU is aligned with the trunk).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def _task(env: gym.Env):
    from training.actions import FootstepAnkleTask

    e = env
    while not isinstance(e, FootstepAnkleTask):
        if not isinstance(e, gym.Wrapper):
            raise TypeError("controllers act in a FootstepAnkleTask env (training.envs.make_env)")
        e = e.env
    return e


class ZeroAction:
    """The scripted walker alone: zero footstep and ankle action."""

    def __init__(self, env: gym.Env | None = None) -> None:
        self.params: dict[str, float] = {}

    def reset(self) -> None:
        """Nothing to forget."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(4, dtype=np.float32)


class ImuAnkleStabiliser:
    """Arm (b): stance-ankle offsets against the IMU tilt (module docstring).

    Args:
        env: the task env it acts in (`training.envs.make_env`, ``gravity_source="imu"``).
        kp: offset per unit tilt [rad/rad].
        kd_s: tilt-rate lead [s].
    """

    def __init__(self, env: gym.Env, kp: float = 1.0, kd_s: float = 0.1) -> None:
        task = _task(env)
        if task.gravity_source != "imu":
            raise ValueError(
                "the IMU stabiliser needs the task's gravity_source='imu' (a real robot's "
                f"attitude filter), got {task.gravity_source!r}"
            )
        s = task.observation_structure
        self._gravity, self._gyro = s["gravity"], s["gyro"]
        self.ankle_scale_rad = task.ankle_scale_rad
        self.params = {"kp": float(kp), "kd_s": float(kd_s)}

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def tilt_offsets(self, obs: np.ndarray) -> np.ndarray:
        """(pitch, roll) ankle offsets [rad] against the tilt, before clipping."""
        g = obs[self._gravity].astype(np.float64)
        w = obs[self._gyro].astype(np.float64)
        pitch = np.arctan2(g[0], -g[2])
        roll = np.arctan2(-g[1], -g[2])
        p = self.params
        return p["kp"] * np.array([pitch + p["kd_s"] * w[1], roll + p["kd_s"] * w[0]])

    def action(self, offsets_rad: np.ndarray) -> np.ndarray:
        """The task action holding ankle offsets (pitch, roll) [rad], no footstep shift."""
        a = np.zeros(4, dtype=np.float32)
        a[2:4] = np.clip(offsets_rad / self.ankle_scale_rad, -1.0, 1.0)
        return a

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.action(self.tilt_offsets(obs))


class CopFeedbackStabiliser(ImuAnkleStabiliser):
    """Arm (c): (b) plus ZMP feedback from the observed force features (module docstring).

    Args:
        env: the task env of a force condition (sensed or estimated).
        kp, kd_s: the tilt terms of (b).
        kz_rad_per_m: offset per metre of ZMP error [rad/m].
        zmp_filter_alpha: low-pass coefficient of the measured ZMP per control step.
        min_force_n: below this total normal force the ZMP is undefined; the error is
            held at 0 (a real robot in flight has no ZMP).
    """

    def __init__(
        self,
        env: gym.Env,
        kp: float = 1.0,
        kd_s: float = 0.1,
        kz_rad_per_m: float = 0.0,
        zmp_filter_alpha: float = 0.3,
        min_force_n: float = 50.0,
    ) -> None:
        super().__init__(env, kp, kd_s)
        task = _task(env)
        s = task.observation_structure
        if "corner_forces" not in s or "cop" not in s:
            raise ValueError("CoP feedback needs a force condition (sensed or estimated)")
        if not 0.0 < zmp_filter_alpha <= 1.0:
            raise ValueError(f"zmp_filter_alpha must be in (0, 1], got {zmp_filter_alpha}")
        self._forces, self._cop = s["corner_forces"], s["cop"]
        self._inner = task.unwrapped
        self.params.update(kz_rad_per_m=float(kz_rad_per_m), zmp_filter_alpha=zmp_filter_alpha)
        self.min_force_n = float(min_force_n)
        self.reset()

    def reset(self) -> None:
        self._error = np.zeros(2)

    def zmp_error(self, obs: np.ndarray) -> np.ndarray:
        """(x, y) measured minus planned ZMP [m, world], unfiltered; 0 if unloaded."""
        inner = self._inner
        k = inner.plan.index(inner.time_s)
        fz = obs[self._forces].astype(np.float64).reshape(2, -1).sum(axis=1)
        total = fz.sum()
        if total < self.min_force_n:
            return np.zeros(2)
        cop = obs[self._cop].astype(np.float64).reshape(2, 2)
        feet = inner.plan.foot_pos[k, :, :2]
        zmp = (fz[:, None] * (feet + cop)).sum(axis=0) / total
        return zmp - inner.plan.zmp_ref[k]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a = self.params["zmp_filter_alpha"]
        self._error += a * (self.zmp_error(obs) - self._error)
        kz = self.params["kz_rad_per_m"]
        zmp_term = kz * np.array([self._error[0], -self._error[1]])
        return self.action(self.tilt_offsets(obs) + zmp_term)


CONTROLLERS = {
    "walker": ZeroAction,
    "imu-ankle": ImuAnkleStabiliser,
    "cop-feedback": CopFeedbackStabiliser,
}
"""Controller classes by name."""
