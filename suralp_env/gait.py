"""Walking pattern: footsteps, contact schedule, ZMP reference, LIPM CoM plan, swing feet.

The paper's timeline (``mode="paper"``): double support (DS) until 0.5 s, then
left single support (LS, the right foot swings), DS, right single support (RS),
..., ten single-support phases, and rest in DS until 10.1 s. The swing feet
advance by one step length each, the last swing brings the feet side by side.
``mode="continuous"`` never stops: steps go on past the planned horizon.

The CoM follows the linear inverted pendulum (LIPM): ZMP p = c - (z_c / g) c_ddot.
The CoM path is one regularised least-squares problem over the whole horizon
(equivalent to preview control with an infinite preview), at rest at both ends.

All arrays are sampled at the simulation rate (1 kHz by default); world frame,
x forward, y left, z up; per-foot axes in order [right, left].
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Literal

import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from scipy.interpolate import CubicSpline

GRAVITY = 9.81


class Phase(IntEnum):
    """Gait phase of a sample: both feet, left foot alone, right foot alone."""

    DS = 0
    LS = 1
    RS = 2


@dataclass(frozen=True)
class GaitParams:
    """Walking-pattern parameters (SI units).

    Attributes:
        mode: "paper" (the paper's 10.1 s walk that stops) or "continuous".
        step_length_m: forward advance of each swing foot per step.
        single_support_s: duration of each single-support phase.
        double_support_s: duration of each double support between steps.
        initial_ds_s: standing double support before the first step (paper: 0.5 s).
        n_steps: single-support phases in "paper" mode (the last one closes the feet).
        duration_s: end of the planned walk (paper: rest at 10.1 s). In "continuous"
            mode, the horizon the plan covers (steps continue past it).
        foot_lift_m: swing-foot apex height.
        lift_exponent: swing height profile h * sin(pi s)^exponent.
        com_height_m: LIPM CoM height (and the CoM height the pelvis is set to).
        foot_separation_m: lateral distance between the feet centres.
        jerk_weight: regularisation of the CoM least squares (per (m/s^3)^2).
        plan_dt_s: step of the least-squares CoM plan (interpolated to dt_s).
        dt_s: sampling of the output arrays (the simulation timestep).
    """

    mode: Literal["paper", "continuous"] = "paper"
    step_length_m: float = 0.15
    single_support_s: float = 0.7
    double_support_s: float = 0.2
    initial_ds_s: float = 0.5
    n_steps: int = 10
    duration_s: float = 10.1
    foot_lift_m: float = 0.04
    lift_exponent: float = 1.5
    com_height_m: float = 0.72
    foot_separation_m: float = 0.18
    jerk_weight: float = 1e-6
    plan_dt_s: float = 0.01
    dt_s: float = 0.001

    def __post_init__(self) -> None:
        if self.mode not in ("paper", "continuous"):
            raise ValueError(f"mode must be 'paper' or 'continuous', got {self.mode!r}")
        for name in (
            "single_support_s",
            "double_support_s",
            "com_height_m",
            "dt_s",
            "plan_dt_s",
            "duration_s",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {self.n_steps}")
        if self.mode == "paper":
            walk_end = self.walk_end_s
            if walk_end > self.duration_s + 1e-9:
                raise ValueError(
                    f"the walk ends at {walk_end:.3f} s, after duration_s={self.duration_s}"
                )

    @property
    def step_period_s(self) -> float:
        """Time from one single-support start to the next."""
        return self.single_support_s + self.double_support_s

    @property
    def walk_end_s(self) -> float:
        """Touchdown of the last swing foot in "paper" mode."""
        return self.initial_ds_s + self.n_steps * self.step_period_s - self.double_support_s

    @property
    def planned_distance_m(self) -> float:
        """Forward displacement of the feet (and CoM) over the "paper" walk."""
        return (self.n_steps - 1) * self.step_length_m


@dataclass(frozen=True)
class WalkPlan:
    """The planned walk, one row per sample (n = number of samples).

    Attributes:
        t_s: (n,) sample times, s.
        phase: (n,) `Phase` values.
        contact: (n, 2) bool planned contact [right, left].
        foot_pos: (n, 2, 3) foot-frame origins (sole) in world, m.
        zmp_ref: (n, 2) ZMP reference (x, y) in world, m.
        com: (n, 3) planned CoM in world, m.
        com_acc: (n, 3) planned CoM acceleration, m/s^2.
        gait_phase: (n,) gait-cycle phase in [0, 1): one cycle is two steps
            starting at each LS onset; 0 before walking starts.
        params: the parameters it was made from.
    """

    t_s: np.ndarray
    phase: np.ndarray
    contact: np.ndarray
    foot_pos: np.ndarray
    zmp_ref: np.ndarray
    com: np.ndarray
    com_acc: np.ndarray
    gait_phase: np.ndarray
    params: GaitParams

    def __len__(self) -> int:
        return len(self.t_s)

    def index(self, t_s: float) -> int:
        """Sample index at time ``t_s``, held at the last sample after the plan ends."""
        return int(min(max(round(t_s / self.params.dt_s), 0), len(self.t_s) - 1))


def _swing_schedule(p: GaitParams, horizon_s: float) -> list[tuple[float, float, int, float]]:
    """(start, end, swing foot index, landing x) of every single-support phase."""
    swings = []
    k = 0
    while True:
        start = p.initial_ds_s + k * p.step_period_s
        if p.mode == "paper" and k >= p.n_steps:
            break
        if p.mode == "continuous" and start > horizon_s:
            break
        swing_foot = 0 if k % 2 == 0 else 1  # LS first: the right foot swings
        last = p.mode == "paper" and k == p.n_steps - 1
        x_land = (k if last else k + 1) * p.step_length_m
        swings.append((start, start + p.single_support_s, swing_foot, x_land))
        k += 1
    return swings


def _com_least_squares(zmp: np.ndarray, p: GaitParams) -> np.ndarray:
    """CoM path (one axis) whose LIPM ZMP best follows ``zmp``, at rest at both ends.

    Minimises ||Z c - zmp||^2 + w ||D3 c||^2 with Z = I - (z_c / g) D2, where D2 and
    D3 are the second and third differences on the plan grid; the first and last
    three samples are pinned to the ZMP (CoM at rest above it).
    """
    n = len(zmp)
    h = p.plan_dt_s
    k = p.com_height_m / GRAVITY
    eye = scipy.sparse.identity(n, format="csr")
    d2 = scipy.sparse.diags([1.0, -2.0, 1.0], [-1, 0, 1], shape=(n, n)) / h**2
    d3 = scipy.sparse.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(n - 3, n)) / h**3
    z_op = eye - k * d2
    lhs = (z_op.T @ z_op + p.jerk_weight * (d3.T @ d3)).tocsc()
    rhs = z_op.T @ zmp
    c = zmp.astype(float).copy()
    c[:3], c[-3:] = zmp[0], zmp[-1]  # at rest above the first and last ZMP
    free = np.arange(3, n - 3)
    pinned = np.r_[0:3, n - 3 : n]
    rhs_free = rhs[free] - lhs[free][:, pinned] @ c[pinned]
    c[free] = scipy.sparse.linalg.spsolve(lhs[free][:, free].tocsc(), rhs_free)
    return c


def make_plan(p: GaitParams | None = None) -> WalkPlan:
    """Plan the whole walk described by ``p`` (see the module docstring)."""
    p = p or GaitParams()
    preview_s = 3.0 if p.mode == "continuous" else 0.0
    horizon_s = p.duration_s
    plan_end_s = horizon_s + preview_s + (2.0 if p.mode == "continuous" else 0.0)
    swings = _swing_schedule(p, plan_end_s - 1.0)
    n = int(round(horizon_s / p.dt_s)) + 1
    t = np.arange(n) * p.dt_s
    half_w = 0.5 * p.foot_separation_m

    def feet_and_phase(times: np.ndarray):
        feet = np.zeros((len(times), 2, 3))
        feet[:, 0, 1] = -half_w
        feet[:, 1, 1] = half_w
        phase = np.full(len(times), Phase.DS, dtype=np.int8)
        for start, end, foot, x_land in swings:
            x_from = feet_x_before[(start, foot)]
            during = (times >= start) & (times < end)
            s = (times[during] - start) / (end - start)
            feet[during, foot, 0] = x_from + (x_land - x_from) * (
                s - np.sin(2 * np.pi * s) / (2 * np.pi)
            )
            feet[during, foot, 2] = p.foot_lift_m * np.sin(np.pi * s) ** p.lift_exponent
            feet[times >= end, foot, 0] = x_land  # later swings overwrite
            phase[during] = Phase.LS if foot == 0 else Phase.RS
        return feet, phase

    # x of each foot before each of its swings
    feet_x_before: dict[tuple[float, int], float] = {}
    last_x = [0.0, 0.0]
    for start, _end, foot, x_land in swings:
        feet_x_before[(start, foot)] = last_x[foot]
        last_x[foot] = x_land

    # ZMP reference on the coarse plan grid, extended past the horizon.
    n_plan = int(round(plan_end_s / p.plan_dt_s)) + 1
    tp = np.arange(n_plan) * p.plan_dt_s
    feet_p, phase_p = feet_and_phase(tp)
    zmp_p = _zmp_reference(tp, feet_p, phase_p, swings, p)
    com_p = np.stack([_com_least_squares(zmp_p[:, i], p) for i in range(2)], axis=1)
    splines = [CubicSpline(tp, com_p[:, i], bc_type="clamped") for i in range(2)]
    com = np.zeros((n, 3))
    com_acc = np.zeros((n, 3))
    for i in range(2):
        com[:, i] = splines[i](t)
        com_acc[:, i] = splines[i](t, 2)
    com[:, 2] = p.com_height_m

    feet, phase = feet_and_phase(t)
    contact = np.ones((n, 2), dtype=bool)
    contact[phase == Phase.LS, 0] = False
    contact[phase == Phase.RS, 1] = False
    zmp = _zmp_reference(t, feet, phase, swings, p)
    gait_phase = np.zeros(n)
    walking = t >= p.initial_ds_s
    gait_phase[walking] = ((t[walking] - p.initial_ds_s) / (2 * p.step_period_s)) % 1.0
    if p.mode == "paper":
        gait_phase[t >= p.walk_end_s] = 0.0
    return WalkPlan(t, phase, contact, feet, zmp, com, com_acc, gait_phase, p)


def _zmp_reference(t, feet, phase, swings, p: GaitParams) -> np.ndarray:
    """ZMP (x, y): on the stance foot in single support, moving linearly across in DS."""
    zmp = np.zeros((len(t), 2))
    stance = np.where(phase == Phase.LS, 1, 0)
    ss = phase != Phase.DS
    zmp[ss] = feet[ss, stance[ss], :2]
    mid = 0.5 * (feet[:, 0, :2] + feet[:, 1, :2])
    ds = ~ss
    zmp[ds] = mid[ds]
    # Transitions: from the midpoint (or the previous stance foot) to the next stance foot.
    prev_end, prev_foot = None, None
    for start, end, foot, _x in swings:
        stance_foot = 1 - foot
        if prev_end is None:
            a, b = 0.2 * start, start  # stand still first, then shift onto the stance foot
            w = (t >= a) & (t < b)
            s = (t[w] - a) / (b - a)
            zmp[w] = (1 - s)[:, None] * mid[w] + s[:, None] * feet[w, stance_foot, :2]
        else:
            a, b = prev_end, start
            w = (t >= a) & (t < b)
            s = (t[w] - a) / max(b - a, 1e-9)
            zmp[w] = (1 - s)[:, None] * feet[w, 1 - prev_foot, :2] + s[:, None] * feet[
                w, stance_foot, :2
            ]
        prev_end, prev_foot = end, foot
    if p.mode == "paper" and prev_end is not None:
        a, b = prev_end, prev_end + p.double_support_s
        w = (t >= a) & (t < b)
        s = (t[w] - a) / (b - a)
        zmp[w] = (1 - s)[:, None] * feet[w, 1 - prev_foot, :2] + s[:, None] * mid[w]
    return zmp
