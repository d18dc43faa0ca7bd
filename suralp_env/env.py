"""`SuralpWalk-v0`: the SURALP biped walking in MuJoCo, observed through raw sensors."""

from __future__ import annotations

import math
from typing import Literal

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from suralp_env import constants as C
from suralp_env.compiled import all_finite, run_substeps
from suralp_env.display import TrackingRenderer, render_modes_for
from suralp_env.gait import GaitParams
from suralp_env.model import RobotParams, build_model
from suralp_env.observation import ObservationLayout
from suralp_env.params import check_ranges
from suralp_env.physics import SuralpPhysics
from suralp_env.pushes import PushDistribution, PushSchedule
from suralp_env.rewards import REWARD_TERMS, RewardWeights, is_fallen, reward_terms, step_state
from suralp_env.sensors import EffortModel, EffortSensor, SensorModel, SensorNoise
from suralp_env.stepinfo import INFO_LEVELS
from suralp_env.streams import EpisodeStreams
from suralp_env.walker import make_reference, settled_state

# MuJoCo resets a blown-up state itself and counts it in these warnings
_W = mujoco.mjtWarning
_BAD_QPOS, _BAD_QVEL, _BAD_QACC = (int(_W.mjWARN_BADQPOS), int(_W.mjWARN_BADQVEL),
                                   int(_W.mjWARN_BADQACC))  # fmt: skip


class SuralpWalkEnv(gym.Env):
    """The SURALP biped (12-DoF legs, 114 kg) walking the paper's 10.1 s timeline.

    Observation (float32, see `OBSERVATION_TABLE` and `observation_structure`): the
    latest raw sample of the trunk IMU and the 12 joint encoders, the gait clock,
    the planned contact flags and the previous action. No privileged state: the
    ground truth goes to ``info`` (see ``docs/env.md`` for every key) and, every
    1 kHz sample of the step, to `substeps` (`suralp_env.stepinfo`).

    Action: float32 Box [-1, 1]^12, in `constants.JOINT_NAMES` order. With
    ``action_mode="residual"`` it offsets the scripted walker's joint targets by
    ``action * action_scale_rad`` (zero action walks); with ``"absolute"`` the
    targets are ``nominal_pose + action * absolute_scale_rad``.

    Keyword arguments (units in brackets):
        robot (RobotParams): the model; defaults to the paper's Table II.
        gait (GaitParams): the walking pattern; ``GaitParams(mode="continuous")``
            walks without stopping.
        control_substeps (int): 1 kHz simulation steps per env step [10 -> 100 Hz].
        action_mode ("residual" | "absolute"): see above.
        action_scale_rad (float): residual scale [rad], default 0.02.
        absolute_scale_rad (float): absolute-mode scale [rad], default 0.5.
        target_speed_mps (float | None): forward speed to track [m/s]; None tracks
            the planned CoM velocity of the walk.
        forward_velocity_weight, alive_weight, upright_weight, action_rate_weight,
            energy_weight (float): reward weights; see `REWARD_TERMS`.
        velocity_tolerance_mps (float): width of the velocity-tracking kernel [m/s].
        min_trunk_height_m (float): terminate below this trunk height [0.45 m].
        max_tilt_rad (float): terminate beyond this trunk tilt [0.7 rad].
        sensor_noise (SensorNoise): IMU and encoder noise; ideal by default.
        effort_model (EffortModel): error model of the joint-effort (motor-current)
            reading in ``substeps["sensors"]["joint_effort"]``; default
            `EffortModel.realistic()` (a current reading is never ideal); pass
            ``EffortModel()`` for the true actuator torque.
        observe_joint_effort (bool): also put the effort reading in the observation.
        friction_range (tuple | None): contact friction coefficient drawn per episode
            from U(lo, hi); set on the floor and on every contact sphere (MuJoCo
            gives a contact the larger of its two geoms' friction).
        payload_mass_range_kg (tuple | None): extra trunk mass per episode, U(lo, hi).
        pushes (PushDistribution | None): how each episode's trunk pushes are
            drawn (`suralp_env.pushes`); ``PushDistribution.recovery()`` is the
            one-push episode of the feedback experiment. None: no pushes.
        push_force_range_n (tuple | None): shorthand for ``pushes=PushDistribution(
            force_range_n=..., duration_s=push_duration_s, interval_s=push_interval_s)``
            (a push every U(interval) s) [N]; not together with ``pushes``.
        push_duration_s (float): length of each push of the shorthand [s].
        push_interval_s (tuple): time between push starts of the shorthand [s].
        info_level ("step" | "substeps"): ``info`` with per-step values only
            (default; light to pickle across vector-env workers) or also every
            per-substep array (`suralp_env.stepinfo`).
        render_mode ("rgb_array" | "depth_array" | "human" | None), width, height.

    Once a step returns ``terminated=True`` (a fall or a diverged simulation), every
    further `step` raises ``gymnasium.error.ResetNeeded`` until `reset` (so does a
    step before the first reset). A ``truncated`` episode can be stepped on.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 50}

    def __init__(
        self,
        *,
        robot: RobotParams | None = None,
        gait: GaitParams | None = None,
        control_substeps: int = 10,
        action_mode: Literal["residual", "absolute"] = "residual",
        action_scale_rad: float = 0.02,
        absolute_scale_rad: float = 0.5,
        target_speed_mps: float | None = None,
        forward_velocity_weight: float = 1.0,
        alive_weight: float = 1.0,
        upright_weight: float = 1.0,
        action_rate_weight: float = 0.1,
        energy_weight: float = 1e-4,
        velocity_tolerance_mps: float = 0.25,
        min_trunk_height_m: float = 0.45,
        max_tilt_rad: float = 0.7,
        sensor_noise: SensorNoise | None = None,
        effort_model: EffortModel | None = None,
        observe_joint_effort: bool = False,
        friction_range: tuple[float, float] | None = None,
        payload_mass_range_kg: tuple[float, float] | None = None,
        pushes: PushDistribution | None = None,
        push_force_range_n: tuple[float, float] | None = None,
        push_duration_s: float = 0.1,
        push_interval_s: tuple[float, float] = (2.0, 4.0),
        info_level: Literal["step", "substeps"] = "step",
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
    ) -> None:
        if action_mode not in ("residual", "absolute"):
            raise ValueError(f"action_mode must be 'residual' or 'absolute', got {action_mode!r}")
        if control_substeps < 1:
            raise ValueError(f"control_substeps must be >= 1, got {control_substeps}")
        if info_level not in INFO_LEVELS:
            raise ValueError(f"info_level must be one of {INFO_LEVELS}, got {info_level!r}")
        # what this machine can render (check_env tries every listed mode)
        modes = render_modes_for(render_mode, self.metadata["render_modes"])
        self.metadata = {**self.metadata, "render_modes": modes}
        check_ranges(
            friction_range=friction_range,
            payload_mass_range_kg=payload_mass_range_kg,
            push_force_range_n=push_force_range_n,
            push_interval_s=push_interval_s,
        )
        self.robot = robot or RobotParams()
        self.gait = gait or GaitParams(dt_s=self.robot.timestep_s)
        self.reference = make_reference(self.robot, self.gait)
        self.plan = self.reference.plan
        self.model = build_model(self.robot)
        self.data = mujoco.MjData(self.model)
        self.physics = SuralpPhysics(self.model)
        self.n_substeps = control_substeps
        self._substep_offsets = np.arange(control_substeps)
        self._warnings = None
        self._reward_keys = tuple(f"reward_{k}" for k in REWARD_TERMS)
        self.dt = control_substeps * self.robot.timestep_s
        self.action_mode = action_mode
        self.action_scale_rad = action_scale_rad
        self.absolute_scale_rad = absolute_scale_rad
        self.target_speed_mps = target_speed_mps
        self.weights = RewardWeights(
            forward_velocity=forward_velocity_weight,
            alive=alive_weight,
            upright=upright_weight,
            action_rate=action_rate_weight,
            energy=energy_weight,
            velocity_tolerance_mps=velocity_tolerance_mps,
        )
        self.min_trunk_height_m = min_trunk_height_m
        self.max_tilt_rad = max_tilt_rad
        self.sensor_model = SensorModel(sensor_noise or SensorNoise())
        self.effort_sensor = EffortSensor(effort_model or EffortModel.realistic())
        self.observe_joint_effort = observe_joint_effort
        self.friction_range = friction_range
        self.payload_mass_range_kg = payload_mass_range_kg
        self.push_distribution = PushDistribution.from_env_kwargs(
            pushes, push_force_range_n, push_duration_s, push_interval_s
        )
        self._nominal_pose = self.reference.q[0].copy()
        self._settled_qpos, self._settled_qvel = settled_state(self.model, self.reference)
        self._planned_speed = np.gradient(self.plan.com[:, 0], self.robot.timestep_s)
        self.info_level = info_level
        self._continuous = self.gait.mode == "continuous"
        self.substeps: dict = {}  # the last step's per-substep arrays (stepinfo.substeps)
        self._layout = ObservationLayout(observe_joint_effort)
        self.observation_table = self._layout.table
        self.observation_structure = self._layout.structure
        self._tails: dict[int, np.ndarray] = {}
        self.observation_space = spaces.Box(-np.inf, np.inf, (self._layout.size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (C.N_JOINTS,), dtype=np.float32)

        self.render_mode = render_mode
        self._renderer = TrackingRenderer(self.model, self.data, width, height, C.TRACKING_CAMERA)
        self._step = 0
        self._prev_action = np.zeros(C.N_JOINTS)
        self._pushes = PushSchedule()
        self._streams = EpisodeStreams(0)
        self._last_obs = np.zeros(self._layout.size, dtype=np.float32)
        self._needs_reset = True  # step() before the first reset() is an error too

    # ------------------------------------------------------------------ episode
    @property
    def time_s(self) -> float:
        return self._step * self.robot.timestep_s

    def episode_rng(self, name: str) -> np.random.Generator:
        """This episode's generator of stream ``name`` (`suralp_env.streams`).

        Every random draw of the env and its wrappers comes from a named stream
        derived from the episode seed, so one seed gives the same physics, pushes
        and noise in every feedback condition. Call after `reset`.
        """
        return self._streams.get(name)

    @property
    def push_schedule(self) -> PushSchedule:
        """This episode's pushes (drawn at reset, or set by `schedule_pushes`)."""
        return self._pushes

    @property
    def payload_kg(self) -> float:
        """This episode's extra trunk mass [kg] (0 without ``payload_mass_range_kg``)."""
        return self.physics.payload_kg

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``options={"pushes": ...}`` sets its pushes: a
        `PushDistribution` to draw them from, or explicit pushes (a sequence of
        `Push` or (start_s, force (3,) N, duration_s); empty: none)."""
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"pushes"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: ['pushes']")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        # the only draw from np_random: every stream of the episode derives from it
        self._streams = EpisodeStreams(int(self.np_random.integers(2**63)))
        self.physics.randomise(
            d, self.episode_rng("physics"), self.friction_range, self.payload_mass_range_kg
        )
        d.qpos[:] = self._settled_qpos
        d.qvel[:] = self._settled_qvel
        d.ctrl[:] = self.reference.servo_target[0]
        mujoco.mj_forward(m, d)
        self.physics.total_mass = float(m.body_subtreemass[self.physics.trunk_body])
        self.sensor_model.reset()
        self.effort_sensor.reset(self.episode_rng("effort"))
        self._step = 0
        self._needs_reset = False
        self._prev_action = np.zeros(C.N_JOINTS)
        self.substeps = {}
        pushes = opts.get("pushes", self.push_distribution)
        if isinstance(pushes, PushDistribution):
            horizon = len(self.plan) * self.robot.timestep_s
            self._pushes = pushes.draw(self.episode_rng("pushes"), self.dt, horizon)
        else:
            self._pushes = PushSchedule(() if pushes is None else pushes)
        rows = d.sensordata[None, :].copy()
        raw = self._read_sensors(rows)
        obs = self._observation(raw, 0)
        info = {"time_s": 0.0, "diverged": False, "pushes": self._pushes.as_list()}
        return obs, info

    def step(self, action):
        if self._needs_reset:
            raise gym.error.ResetNeeded(
                "SuralpWalkEnv.step: the episode has terminated (fell or diverged) or was "
                "never reset; call reset() first"
            )
        action = self._validate_action(action)
        k0, n, end = self._step, self.n_substeps, len(self.plan)
        inside = k0 + n <= end
        # plan sample of each substep (the plan's last one past its end)
        plan_idx = slice(k0, k0 + n) if inside else np.minimum(k0 + self._substep_offsets, end - 1)
        if self.action_mode == "residual":
            targets = self.reference.servo_target[plan_idx] + self.action_scale_rad * action
        else:
            targets = np.broadcast_to(
                self._nominal_pose + self.absolute_scale_rad * action, (n, C.N_JOINTS)
            )
        rows, push = self._simulate(targets, k0)
        self._step += n
        if self._warnings is None:  # a live view of MjData's warning counters
            self._warnings = self.data.warning.number
        w = self._warnings
        if w[_BAD_QPOS] or w[_BAD_QVEL] or w[_BAD_QACC] or not all_finite(rows, self.data.qpos):
            return self._diverged_step(action)

        ph = self.physics
        raw = self._read_sensors(rows)
        truth = ph.truth(rows, push)
        effort = truth["joint_effort"] = rows[:, ph.joint_effort]
        last = k0 + n - 1 if inside else end - 1
        obs = self._observation(raw, last)
        state = step_state(truth, effort, rows[:, ph.joint_vel])
        k = min(self._step - 1, end - 1)
        target = self._planned_speed[k] if self.target_speed_mps is None else self.target_speed_mps
        terms = reward_terms(self.weights, state, target, action, self._prev_action)
        reward = float(sum(terms.values()))
        terminated = is_fallen(state, self.min_trunk_height_m, self.max_tilt_rad)
        self._needs_reset = terminated
        # a continuous walk ends where its plan does (a "paper" walk rests in place)
        truncated = self._continuous and self._step >= end - 1
        self._prev_action = action
        raw["t_s"] = np.arange(k0, k0 + n) * self.robot.timestep_s
        plan = self.plan
        self.substeps = {
            "sensors": raw,
            # copies (a slice of the plan would be a view into it)
            "planned_contact": plan.contact[plan_idx].copy() if inside else plan.contact[plan_idx],
            "planned_phase": plan.phase[plan_idx].copy() if inside else plan.phase[plan_idx],
            "truth": truth,
        }
        info = {
            "time_s": self._step * self.robot.timestep_s,
            "true_corner_forces": truth["corner_forces"][-1],
            "true_cop": truth["cop_in_foot"][-1],
            "push_force_n": push[0],
            "diverged": False,
            "fell": terminated,
        }
        info.update(zip(self._reward_keys, terms.values(), strict=True))
        if self.info_level == "substeps":
            info.update(self.substeps)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _simulate(self, targets: np.ndarray, k0: int) -> tuple[np.ndarray, np.ndarray]:
        """Run the step's substeps from plan sample ``k0`` with servo ``targets`` (n, 12)
        rad (`compiled.run_substeps`); returns the sensordata rows (n, nsensordata)
        and the pushes (n, 3) N."""
        n = targets.shape[0]
        push = np.zeros((n, 3))
        has_push = len(self._pushes) > 0
        if has_push:
            dt, force_at = self.robot.timestep_s, self._pushes.force_at
            for i in range(n):
                push[i] = force_at((k0 + i) * dt)
        rows = run_substeps(self.model, self.data, targets, push, has_push,
                            self.physics.trunk_body)  # fmt: skip
        return rows, push

    def _validate_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (C.N_JOINTS,):
            raise ValueError(f"action must have shape ({C.N_JOINTS},), got {a.shape}")
        # a finite sum is the cheap test (a sum overflowing to inf: the exact test decides)
        if not math.isfinite(sum(a.tolist())) and not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a}")
        return np.minimum(np.maximum(a, -1.0), 1.0)  # np.clip without its overhead

    def _read_sensors(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Raw samples through the effort model (true joint speed) then the IMU/encoders."""
        raw = self.physics.raw_samples(rows)
        # an ideal model changes nothing and draws nothing (its streams are not needed)
        if not self.effort_sensor.is_ideal():
            self.effort_sensor.apply(raw, self.episode_rng("effort"))
        if not self.sensor_model.is_ideal():
            self.sensor_model.apply(raw, self.episode_rng("imu"), self.episode_rng("encoders"))
        return raw

    def schedule_pushes(self, pushes) -> None:
        """Replace the rest of this episode's pushes by explicit ones (after `reset`).

        Args:
            pushes: sequence of `Push` or (start_s, force (3,) N in world axes,
                duration_s); applied at the trunk's CoM from start_s for duration_s,
                through the same path as drawn pushes (so ``substeps["truth"]["push_force"]``
                and Newton's law in the truth include them). Empty: no pushes.
                ``reset(options={"pushes": ...})`` does the same from the start.
        """
        self._pushes = PushSchedule(pushes)

    def _observation(self, raw: dict[str, np.ndarray], plan_idx: int) -> np.ndarray:
        plan = self.plan
        tail = self._tails.get(plan_idx)  # the plan's part of the observation, per sample
        if tail is None:
            tail = self._tails[plan_idx] = self._layout.plan_tail(
                plan.gait_phase[plan_idx], plan.contact[plan_idx]
            )
        obs = self._layout.fill(raw, tail, self._prev_action)
        self._last_obs = obs
        return obs

    def _diverged_step(self, action):
        """The simulation blew up: end the episode, flag it, keep the process alive."""
        self._prev_action = action
        self._needs_reset = True
        self.substeps = {}
        info = {"time_s": self.time_s, "diverged": True, "fell": False}
        info.update(dict.fromkeys(self._reward_keys, 0.0))
        return self._last_obs.copy(), 0.0, True, False, info

    # ---------------------------------------------------------------- render
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        return self._renderer.render(self.render_mode)

    def __getstate__(self) -> dict:
        # a view into MjData: a copy takes one of its own data's at its next step
        return {**self.__dict__, "_warnings": None}

    def close(self) -> None:
        self._renderer.close()
