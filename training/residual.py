"""Residual policies on top of a fixed controller: the task env the policy acts in.

`ResidualTask` wraps a `training.actions.FootstepAnkleTask` env and a base
controller (controller (b), `training.controllers.ImuAnkleStabiliser`). The
policy's action ``r`` (Box[-1, 1]^4, the task's footstep + ankle units) is added
to the base controller's: the task receives ``clip(base(obs) + residual_scale r,
-1, 1)``. Zero residual is exactly the base controller (tested). Over a
`training.hip.TrunkTiltTask` env the action is 6-dim (the trunk's pitch and roll
after the task's four), (b) reads the legs' frame (`training.hip.TiltCompensated`)
and leaves the trunk upright, and the commanded tilt and its rate (the hip env's
appended slices) join the ``common`` block.

Observation (float32), laid out for an asymmetric actor-critic
(`training.asymmetric`), in three blocks (`ObsLayout`):

- ``common``: the task observation without its force features (identical in
  every feedback condition: IMU, encoders, gait clock, gravity from the IMU
  attitude filter, ``q - q_plan``, support phase, filtered total action);
- ``force``: the condition's force features (corner forces and CoP; empty for
  ``none``);
- ``privileged`` (critic only, the same in every condition, from the simulator):
  the CoM error (x, y) [m] and capture-point error (x, y) [m] against the plan
  (capture point c + v / omega, omega = sqrt(g / z_c) of the plan's LIPM), the
  push force on the trunk (x, y) [kN] during the control step, the payload [kg]
  and the foot friction coefficient of the episode.

The actor reads ``common`` and ``force``; the critic ``common`` and
``privileged``. Reward: the task's, with its action term taken on the residual
alone (penalising the base controller's own action would pull the residual into
cancelling it): ``-action_weight mean(r^2)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from suralp_env import substeps
from training.controllers import ImuAnkleStabiliser, _task

GRAVITY_M_S2 = 9.81
FORCE_KEYS = ("corner_forces", "cop")
"""Task observation slices that hold a condition's force features."""
PRIVILEGED = (
    "com_err_x",
    "com_err_y",
    "cp_err_x",
    "cp_err_y",
    "push_x_kn",
    "push_y_kn",
    "payload_kg",
    "friction",
)
"""Names of the privileged (critic-only) values, in order."""


@dataclass(frozen=True)
class ObsLayout:
    """Sizes of the three observation blocks: [common | force | privileged]."""

    n_common: int
    n_force: int
    n_privileged: int = len(PRIVILEGED)

    @property
    def n_actor(self) -> int:
        return self.n_common + self.n_force

    @property
    def n_total(self) -> int:
        return self.n_common + self.n_force + self.n_privileged


def task_index(task_env: gym.Env) -> tuple[np.ndarray, np.ndarray]:
    """(common, force) column indices of a task env's observation (a `FootstepAnkleTask`,
    or a wrapper that appends to it: those columns are common)."""
    task = _task(task_env)
    n = task_env.observation_space.shape[0]
    force = np.zeros(n, dtype=bool)
    for key in FORCE_KEYS:
        if key in task.observation_structure:
            force[task.observation_structure[key]] = True
    return np.flatnonzero(~force), np.flatnonzero(force)


def privileged_features(
    env: gym.Env, after_step: bool, plan_lead_s: float = 0.0, clock_rate: float = 1.0
) -> np.ndarray:
    """(8,) privileged values (`PRIVILEGED`) of a SURALP env (any wrapper) now.

    After a step they come from its substeps' truth (`suralp_env.substeps`, at any
    info level); at reset (``after_step`` False) or after a diverged step the CoM is
    read from the simulator state and the push is zero. The errors are taken against
    the plan at ``time_s + plan_lead_s``, its velocity times ``clock_rate`` (a re-timed
    walk, `training.timing.StepTimingTask`: the plan the walker follows).
    """
    inner = env.unwrapped
    plan = inner.plan
    k = plan.index(inner.time_s + plan_lead_s)
    dt = plan.params.dt_s
    omega = np.sqrt(GRAVITY_M_S2 / plan.params.com_height_m)
    lo, hi = max(k - 1, 0), min(k + 1, len(plan) - 1)
    plan_vel = clock_rate * (plan.com[hi, :2] - plan.com[lo, :2]) / (max(hi - lo, 1) * dt)
    truth = substeps(env).get("truth") if after_step else None
    if truth is None:
        com = inner.data.subtree_com[inner.physics.trunk_body, :2].copy()
        vel = np.zeros(2)
        push = np.zeros(2)
    else:
        com, vel = truth["com_pos"][-1, :2], truth["com_vel"][-1, :2]
        push = truth["push_force"][:, :2].mean(axis=0)
    com_err = com - plan.com[k, :2]
    cp_err = com_err + (vel - plan_vel) / omega
    friction = float(inner.model.geom_friction[inner.physics.floor_geom, 0])
    return np.concatenate([com_err, cp_err, push / 1000.0, [inner.payload_kg, friction]])


def base_controller(env: gym.Env, base_params: dict[str, float]):
    """Controller (b) with gains ``base_params`` for a task env: in a
    `training.hip.TrunkTiltTask` env on the legs' frame, its action padded to 6."""
    base = ImuAnkleStabiliser(env, **base_params)
    shape = env.action_space.shape
    if shape == (6,):
        from training.hip import TiltCompensated

        return TiltCompensated(base, env)
    if shape != (4,):
        raise ValueError(
            "residual policies act in the task (4-dim action) or a training.hip.TrunkTiltTask "
            f"over it (6-dim), got an env with action shape {shape}"
        )
    return base


class ResidualTask(gym.Wrapper):
    """The residual task (module docstring) over a `FootstepAnkleTask` env.

    Args:
        env: the task env (`training.envs.make_env`, ``gravity_source="imu"``).
        base_params: the base controller's gains (``kp``, ``kd_s``).
        residual_scale: task action per unit residual.
        action_weight: weight of the residual's action penalty.
    """

    def __init__(
        self,
        env: gym.Env,
        base_params: dict[str, float],
        residual_scale: float = 1.0,
        action_weight: float = 0.1,
    ) -> None:
        super().__init__(env)
        if not residual_scale > 0:
            raise ValueError(f"residual_scale must be positive, got {residual_scale}")
        self.base = base_controller(env, base_params)
        self.residual_scale = float(residual_scale)
        self.action_weight = float(action_weight)
        self._common, self._force = task_index(env)
        self.layout = ObsLayout(len(self._common), len(self._force))
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.layout.n_total,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, env.action_space.shape, dtype=np.float32)
        self._task_obs: np.ndarray | None = None

    def _obs(self, task_obs: np.ndarray, after_step: bool) -> np.ndarray:
        self._task_obs = task_obs
        priv = privileged_features(self.env, after_step)
        return np.concatenate([task_obs[self._common], task_obs[self._force], priv]).astype(
            np.float32
        )

    def actor_observation(self, task_obs: np.ndarray) -> np.ndarray:
        """The observation of a task observation with the privileged block zeroed (what
        a deployed actor has; the actor never reads that block)."""
        out = np.zeros(self.layout.n_total, dtype=np.float32)
        out[: self.layout.n_common] = task_obs[self._common]
        out[self.layout.n_common : self.layout.n_actor] = task_obs[self._force]
        return out

    def total_action(self, task_obs: np.ndarray, residual: np.ndarray) -> np.ndarray:
        """(4,) or (6,) task action: the base controller's plus the scaled residual,
        clipped."""
        r = np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)
        return np.clip(self.base(task_obs) + self.residual_scale * r, -1.0, 1.0).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.base.reset()
        return self._obs(obs, False), info

    def step(self, action):
        r = np.asarray(action, dtype=np.float64)
        if r.shape != self.action_space.shape or not np.isfinite(r).all():
            raise ValueError(
                f"residual action must be a finite {self.action_space.shape} vector, got {action!r}"
            )
        r = np.clip(r, -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(
            self.total_action(self._task_obs, r)
        )
        if "reward_action" in info:
            new = -self.action_weight * float(np.mean(r**2))
            reward += new - info["reward_action"]
            info["reward_action"] = new
        return self._obs(obs, True), float(reward), terminated, truncated, info


class PolicyController:
    """A trained residual policy as a controller of the task env (for `run_episode`).

    Args:
        task_env: the `FootstepAnkleTask` env it acts in (no `ResidualTask` needed).
        policy: an SB3 policy over `ResidualTask` observations.
        base_params, residual_scale: as in `ResidualTask`.
        normalize: the training `VecNormalize`'s ``normalize_obs`` (or None).
    """

    def __init__(
        self,
        task_env: gym.Env,
        policy,
        base_params: dict[str, float],
        residual_scale: float = 1.0,
        normalize: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self._residual = ResidualTask(task_env, base_params, residual_scale)
        self.policy = policy
        self.normalize = normalize
        self.params = {"base": dict(base_params), "residual_scale": residual_scale}
        self.last_residual: np.ndarray | None = None  # (4,) or (6,) of the last call

    def reset(self) -> None:
        """The base controller is stateless; the policy has no memory."""
        self._residual.base.reset()

    def residual(self, task_obs: np.ndarray) -> np.ndarray:
        """(4,) or (6,) deterministic residual action of a task observation."""
        x = self._residual.actor_observation(task_obs)
        if self.normalize is not None:
            x = self.normalize(x)
        act, _ = self.policy.predict(x, deterministic=True)
        return np.asarray(act, dtype=np.float64)

    def __call__(self, task_obs: np.ndarray) -> np.ndarray:
        """(4,) or (6,) task action; the residual it holds is kept in ``last_residual``."""
        self.last_residual = self.residual(task_obs)
        return self._residual.total_action(task_obs, self.last_residual)
