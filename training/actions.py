"""`FootstepAnkleTask`: the prototype's footstep + ankle action, observation and reward.

A 4-dim action on top of the scripted walker, built only from the env's public
pieces (``plan``, ``reference``, `suralp_env.leg_ik`, ``robot``):

- ``a[0:2] * footstep_scale_m`` (x, y) moves the current swing foot's planned
  landing point. The shift is blended in over the swing (smoothstep of the swing
  progress) and held through the following stance; the foot's next swing blends
  from it to that swing's own shift, so shifts never accumulate.
- ``a[2:4] * ankle_scale_rad`` (pitch, roll) offsets the stance ankle(s); each
  foot's ankle weight follows its planned contact through a low-pass filter.

The action is low-passed (``y += alpha (a - y)`` every control step) before use.
``plan_lead_s`` (0 unless `training.timing.StepTimingTask` sets it) runs the gait's
clock ahead of the env's (behind if negative): the joint targets follow the
reference at plan time, the residual carrying its difference from the env's own.
``trunk_tilt_rad`` (0 unless `training.hip.TrunkTiltTask` sets it) tilts the trunk's
commanded orientation by (pitch, roll) about its origin: the hips move with it and
the legs' IK holds the feet where they were (the hip strategy's lever).
Joint targets come from the analytic leg IK, and are passed to the wrapped env as
its ``residual`` action; the env must therefore be built with a residual scale
large enough for them (`RESIDUAL_SCALE_RAD`, see `training.envs`).

Observation: the inner observation without its 12-dim ``prev_action`` (the
residual the wrapper sent) and with, appended: the gravity direction in trunk
axes (3; ``gravity_source="truth"``: from the simulated trunk orientation, as in
the prototype; ``"imu"``: from a Mahony attitude filter run on every 1 kHz IMU
sample, what a real robot can have), ``q - q_plan`` (12, rad), the planned
support phase one-hot (3, DS/LS/RS) and the filtered action (4). Force features
of the feedback wrappers stay where they were (after the base observation), so the
three conditions differ only there.

Reward (each term in ``info["reward_<term>"]``, summing to the reward; the env's
own terms are replaced): ``alive`` 1, ``com`` 0.5 exp(-(|c_xy - c_plan,xy| / 0.1 m)^2),
``upright`` -tilt^2, ``action`` -0.1 mean(a^2), ``fall`` -20 when the episode
ends by a fall.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from estimator import MahonyFilter
from suralp_env import Phase, hip_offsets, leg_ik, substeps, tilt_from_quat

RESIDUAL_SCALE_RAD = 0.5
"""``action_scale_rad`` the inner env needs: the largest joint offset the IK may ask."""

TASK_REWARD_TERMS = ("alive", "com", "upright", "action", "fall")


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def checked_action(action, size: int) -> np.ndarray:
    """The policy's action as a float64 array of shape (size,), or a ValueError naming
    the wrong shape or the non-finite entries (a NaN from a diverged policy must not
    reach the filters or the IK)."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (size,):
        raise ValueError(f"action must have shape ({size},), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {a}")
    return a


def tilt_rotation(tilt_rad: np.ndarray) -> np.ndarray:
    """(3, 3) trunk orientation in world for a (pitch, roll) tilt [rad], no yaw.

    R = Ry(pitch) Rx(roll): pitch > 0 leans the trunk forward (+x), roll > 0 leans it
    right (-y), the signs of `training.controllers`' tilt.
    """
    pitch, roll = (float(v) for v in tilt_rad)
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return ry @ rx


def _gravity_in_trunk(quat_wxyz: np.ndarray) -> np.ndarray:
    """Unit gravity direction (world -z) in trunk axes: -R^T e_z from a wxyz quaternion."""
    w, x, y, z = quat_wxyz
    # third row of R (R maps trunk -> world), i.e. R^T e_z
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    return -np.array([r20, r21, r22])


class FootstepAnkleTask(gym.Wrapper):
    """Footstep + ankle action, task observation and push-recovery reward (module doc).

    Args:
        env: a ``SuralpWalk-v0`` env (possibly with a force wrapper), built with
            ``action_mode="residual"`` and ``action_scale_rad=RESIDUAL_SCALE_RAD``.
        footstep_scale_m: landing-point shift per unit action [m].
        ankle_scale_rad: stance-ankle offset per unit action [rad].
        action_filter_alpha: low-pass coefficient per control step, in (0, 1].
        com_tolerance_m: width of the CoM-tracking kernel [m].
        com_weight, upright_weight, action_weight, fall_penalty: reward weights.
        gravity_source: where the observed gravity direction comes from: ``"truth"``
            (the simulated trunk orientation) or ``"imu"`` (`MahonyFilter` on the
            IMU samples of ``suralp_env.substeps(env)["sensors"]``, the IMU being aligned
            with the trunk).
        attitude_kp: the Mahony filter's accelerometer gain [rad/s per unit error]
            with ``gravity_source="imu"``; its tilt follows the accelerometer with a
            time constant ~1/kp s. Walking accelerations tilt the measured specific
            force, so a low gain (gyro-led) tracks the tilt better in a walk.
    """

    def __init__(
        self,
        env: gym.Env,
        *,
        footstep_scale_m: float = 0.10,
        ankle_scale_rad: float = 0.05,
        action_filter_alpha: float = 0.25,
        com_tolerance_m: float = 0.1,
        com_weight: float = 0.5,
        upright_weight: float = 1.0,
        action_weight: float = 0.1,
        fall_penalty: float = 20.0,
        gravity_source: str = "truth",
        attitude_kp: float = 0.5,
    ) -> None:
        super().__init__(env)
        inner = env.unwrapped
        if gravity_source not in ("truth", "imu"):
            raise ValueError(f"gravity_source must be 'truth' or 'imu', got {gravity_source!r}")
        self.gravity_source = gravity_source
        self._attitude = MahonyFilter(kp=attitude_kp) if gravity_source == "imu" else None
        if inner.action_mode != "residual":
            raise ValueError(f"needs action_mode='residual', got {inner.action_mode!r}")
        if not 0.0 < action_filter_alpha <= 1.0:
            raise ValueError(f"action_filter_alpha must be in (0, 1], got {action_filter_alpha}")
        for name, value in (
            ("footstep_scale_m", footstep_scale_m),
            ("ankle_scale_rad", ankle_scale_rad),
            ("com_tolerance_m", com_tolerance_m),
        ):
            if not value > 0:
                raise ValueError(f"{name} must be positive, got {value}")
        self.footstep_scale_m = footstep_scale_m
        self.ankle_scale_rad = ankle_scale_rad
        self.alpha = action_filter_alpha
        self.com_tolerance_m = com_tolerance_m
        self.weights = {
            "com": com_weight,
            "upright": upright_weight,
            "action": action_weight,
            "fall": fall_penalty,
        }
        self._inner = inner
        rp = inner.robot
        self._hips = hip_offsets(rp)
        self._ankle_up = np.array([0.0, 0.0, rp.sole_to_ankle_m])
        self._swing_foot, self._swing_s = self._swing_tables(inner.plan)

        n_in = env.observation_space.shape[0]
        struct = {  # the innermost wrapper's layout that fits (force features included)
            name: sl
            for name, sl in env.get_wrapper_attr("observation_structure").items()
            if sl.stop <= n_in
        }
        prev = struct["prev_action"]
        self._keep = np.r_[0 : prev.start, prev.stop : n_in]
        self._q_slice = struct["joint_pos"]
        self._accel_slice, self._gyro_slice = struct["accelerometer"], struct["gyro"]
        self.observation_structure = self._task_structure(struct, prev)
        n_out = len(self._keep) + 3 + 12 + 3 + 4
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_out,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self._reset_state()

    def _task_structure(self, inner: dict[str, slice], prev: slice) -> dict[str, slice]:
        """Slices of this wrapper's observation: the inner ones without ``prev_action``,
        then ``gravity`` (3), ``joint_pos_error`` (12, rad), ``support_phase`` (3,
        DS/LS/RS one-hot), ``filtered_action`` (4)."""
        n = prev.stop - prev.start
        out = {}
        for name, sl in inner.items():
            if name == "prev_action":
                continue
            shift = n if sl.start >= prev.stop else 0
            out[name] = slice(sl.start - shift, sl.stop - shift)
        start = len(self._keep)
        for name, size in (
            ("gravity", 3),
            ("joint_pos_error", 12),
            ("support_phase", 3),
            ("filtered_action", 4),
        ):
            out[name] = slice(start, start + size)
            start += size
        return out

    # ------------------------------------------------------------------ tables
    @staticmethod
    def _swing_tables(plan) -> tuple[np.ndarray, np.ndarray]:
        """Per plan sample: the swinging foot (-1 in DS) and its swing progress in [0, 1]."""
        n = len(plan)
        foot = np.full(n, -1, dtype=np.int8)
        foot[plan.phase == Phase.LS] = 0  # left stands, right swings
        foot[plan.phase == Phase.RS] = 1
        progress = np.zeros(n)
        edges = np.flatnonzero(np.diff(np.r_[-1, foot, -1]) != 0)
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            if foot[a] >= 0:
                progress[a:b] = (np.arange(a, b) - a + 1) / (b - a)
        return foot, progress

    def swing_foot(self, k: int) -> int:
        """The foot swinging at plan sample ``k``: 0 right, 1 left, -1 in double support."""
        return int(self._swing_foot[k])

    def _reset_state(self) -> None:
        self._filtered = np.zeros(4)
        self._held = np.zeros((2, 2))  # each foot's landing shift held in stance (x, y)
        self._from = np.zeros((2, 2))  # shift at the start of the current swing
        self._ankle_w = np.ones(2)
        self._was_swing = -1
        self.plan_lead_s = 0.0  # how far the gait's clock runs ahead of the env's [s]
        self.trunk_tilt_rad = np.zeros(2)  # commanded trunk (pitch, roll) offset [rad]

    # ---------------------------------------------------------------- episode
    def _plan_index(self) -> int:
        return self._inner.plan.index(self._inner.time_s)

    def _task_obs(self, obs: np.ndarray) -> np.ndarray:
        inner = self._inner
        k = self._plan_index()
        q = obs[self._q_slice]
        phase = np.zeros(3)
        phase[int(inner.plan.phase[k])] = 1.0
        if self._attitude is None:
            gravity = _gravity_in_trunk(inner.data.qpos[3:7])
        else:
            gravity = _gravity_in_trunk(self._attitude.quat)
        return np.concatenate(
            [obs[self._keep], gravity, q - inner.reference.q[k], phase, self._filtered]
        ).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._reset_state()
        if self._attitude is not None:  # the first update aligns tilt with the accelerometer
            self._attitude.reset()
            dt = self._inner.robot.timestep_s
            self._attitude.update(obs[self._gyro_slice], obs[self._accel_slice], dt)
        return self._task_obs(obs), info

    def joint_offsets(self, k: int) -> np.ndarray:
        """(12,) joint offsets [rad] from the current filtered action at plan sample ``k``.

        Advances the footstep state (swing blending, stance hold); call once per step.
        """
        inner = self._inner
        plan, ref = inner.plan, inner.reference
        swing = int(self._swing_foot[k])
        target = self.footstep_scale_m * self._filtered[0:2]
        if swing != self._was_swing:
            if self._was_swing >= 0:  # the previous swing foot has landed: hold its shift
                self._from[self._was_swing] = self._held[self._was_swing]
            if swing >= 0:
                self._from[swing] = self._held[swing]
            self._was_swing = swing
        if swing >= 0:
            blend = _smoothstep(self._swing_s[k])
            self._held[swing] = self._from[swing] + blend * (target - self._from[swing])
        contact = plan.contact[k].astype(float)
        self._ankle_w += self.alpha * (contact - self._ankle_w)
        feet = plan.foot_pos[k].copy()
        feet[:, :2] += self._held
        hips = ref.trunk_pos[k] + self._hips
        rp = inner.robot
        q_plan = leg_ik(
            hips, plan.foot_pos[k] + self._ankle_up, None, None, rp.upper_leg_m, rp.lower_leg_m
        )
        trunk_rot = None
        if self.trunk_tilt_rad.any():  # the hips turn with the trunk about its origin
            trunk_rot = tilt_rotation(self.trunk_tilt_rad)
            hips = ref.trunk_pos[k] + self._hips @ trunk_rot.T
        q_new = leg_ik(hips, feet + self._ankle_up, None, trunk_rot, rp.upper_leg_m, rp.lower_leg_m)
        delta = (q_new - q_plan).reshape(12)
        ankle = self.ankle_scale_rad * self._filtered[2:4]
        for f in range(2):
            delta[6 * f + 4 : 6 * f + 6] += self._ankle_w[f] * ankle
        return delta

    def step(self, action):
        a = checked_action(action, 4)
        a = np.clip(a, -1.0, 1.0)
        self._filtered += self.alpha * (a - self._filtered)
        inner = self._inner
        end = len(inner.plan) - 1
        k_now = min(self._plan_index() + inner.n_substeps // 2, end)
        k = k_now
        if self.plan_lead_s != 0.0:  # re-timed: the reference at plan time, not env time
            k = min(inner.plan.index(inner.time_s + self.plan_lead_s) + inner.n_substeps // 2, end)
        offsets = self.joint_offsets(k)
        if k != k_now:
            target = inner.reference.servo_target
            offsets = offsets + (target[k] - target[k_now])
        residual = offsets / inner.action_scale_rad
        obs, _, terminated, truncated, info = self.env.step(
            np.clip(residual, -1.0, 1.0).astype(np.float32)
        )
        sub = substeps(self.env)  # the step's 1 kHz arrays at any info level ({} if diverged)
        if self._attitude is not None and "sensors" in sub:
            sensors, dt = sub["sensors"], self._inner.robot.timestep_s
            for gyro, accel in zip(sensors["gyro"], sensors["accelerometer"], strict=True):
                self._attitude.update(gyro, accel, dt)
        terms = self._reward_terms(info, sub, a, terminated)
        for name in [key for key in info if key.startswith("reward_")]:
            del info[name]
        info.update({f"reward_{t}": v for t, v in terms.items()})
        return self._task_obs(obs), float(sum(terms.values())), terminated, truncated, info

    def _reward_terms(
        self, info: dict, sub: dict, a: np.ndarray, terminated: bool
    ) -> dict[str, float]:
        w = self.weights
        fell = bool(info.get("fell", False)) or bool(info.get("diverged", False))
        if info.get("diverged"):
            return {"alive": 0.0, "com": 0.0, "upright": 0.0, "action": 0.0, "fall": -w["fall"]}
        truth = sub["truth"]
        k = self._plan_index()
        err = np.linalg.norm(truth["com_pos"][-1, :2] - self._inner.plan.com[k, :2])
        tilt = float(tilt_from_quat(truth["base_quat"][-1]))
        return {
            "alive": 1.0,
            "com": w["com"] * float(np.exp(-((err / self.com_tolerance_m) ** 2))),
            "upright": -w["upright"] * tilt**2,
            "action": -w["action"] * float(np.mean(a**2)),
            "fall": -w["fall"] if (terminated and fell) else 0.0,
        }
