"""Contact-state estimation from what a robot without force sensors has.

Per foot, three kinds of evidence:

- the effort-implied normal force (``effort.EffortRows.leg_wrenches``): the load
  each leg's joint efforts say its foot carries, with no contact assumption;
- kinematics: the height of the foot's lowest contact point above the other
  foot's (world axes, from the orientation filter and the encoders);
- the planned schedule, as a prior that moves the force thresholds.

A foot switches on when its implied force rises above ``on`` and its lowest point
is within ``max_height_m`` of the other foot's; it switches off when the force
falls below ``off`` or the foot rises above ``max_height_m``; ``on``/``off`` are
the ``*_planned`` thresholds while the plan says the foot is down and the
``*_unplanned`` ones while it says the foot swings (hysteresis with a prior).
Without efforts, kinematics alone decides: on below ``touch_height_m``, off above
``max_height_m``, the plan breaking ties while both feet are low.

Flight: the ground force the dynamics need (``|m (c_ddot - g)|``, from the IMU or
inverse dynamics) below ``flight_force_share`` of the robot's weight, with no foot's
implied force above its ``on`` threshold, means nothing pushes on the robot: both
feet are off. Otherwise some foot must carry the weight, and if every foot's
evidence says "off" the more loaded (or lower) one is kept down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class ContactThresholds:
    """Thresholds of `ContactEstimator` (N and m).

    Defaults: above the effort-implied force noise of a swinging foot with the
    realistic effort model (1st-99th percentile -55..+57 N on the scripted walk).

    Attributes:
        on_planned_n, off_planned_n: force hysteresis while the plan says "down".
        on_unplanned_n, off_unplanned_n: the same while the plan says "swing".
        max_height_m: a foot whose lowest point is this far above the other foot's
            is in the air, whatever the forces say.
        touch_height_m: kinematics-only mode: a foot this low touches.
        flight_force_share: below this share of the weight (m |g|), the ground force
            the dynamics need says "flight" (free fall: the accelerometer reads ~0).
        off_qp_n: a foot in contact switches off when the normal force the previous
            sample's QP 1 gave it falls below this (when the caller passes it:
            ``effort-aware``, whose QP 1 fuses every row and follows a foot unloading
            far better than that leg's rows alone).
        off_leg_samples: with ``off_qp_n`` in use, a foot in contact also switches off
            on its leg's own implied force (a push on the trunk is an external force
            QP 1 can only spread over the flagged feet; a leg's rows do not see it):
            once the mean of the last ``off_leg_samples`` samples of it since the foot
            switched on is below ``off_leg_mean_share`` x ``off`` (``off_leg_rule=
            "mean"``), or once it has stayed below ``off`` for that many samples in a
            row (``"run"``, the first rule of issue 13, which one sample above
            ``off`` restarts: a foot leaving the ground under load reads -100..+45 N
            for tens of ms and kept it down 15-30 ms too long).
        on_max_height_m: with efforts, a foot off the ground switches on only while its
            lowest point is less than this above the other foot's (None: up to
            ``max_height_m``): the implied force of a swinging leg braking its foot
            before touchdown can exceed ``on`` (measured on pushed walks: 6-19 mm up;
            true touchdowns read below 10 mm).
    """

    on_planned_n: float = 60.0
    off_planned_n: float = 30.0
    on_unplanned_n: float = 80.0
    off_unplanned_n: float = 40.0
    max_height_m: float = 0.02
    touch_height_m: float = 0.003
    flight_force_share: float = 0.25
    off_qp_n: float = 15.0
    off_leg_samples: int = 15
    off_leg_rule: str = "mean"
    off_leg_mean_share: float = 0.5
    on_max_height_m: float | None = 0.01

    def __post_init__(self) -> None:
        if not (self.off_planned_n < self.on_planned_n and
                self.off_unplanned_n < self.on_unplanned_n):  # fmt: skip
            raise ConfigError("contact thresholds: each 'off' must be below its 'on'")
        if not 0 < self.touch_height_m < self.max_height_m:
            raise ConfigError("contact thresholds: need 0 < touch_height_m < max_height_m")
        if not 0 <= self.flight_force_share < 1:
            raise ConfigError("contact thresholds: need 0 <= flight_force_share < 1")
        if self.off_leg_rule not in ("mean", "run"):
            raise ConfigError(f"contact thresholds: off_leg_rule={self.off_leg_rule!r}, "
                              "expected 'mean' or 'run'")  # fmt: skip
        if not (int(self.off_leg_samples) >= 1 and 0 < self.off_leg_mean_share <= 1):
            raise ConfigError("contact thresholds: need off_leg_samples >= 1 and "
                              "0 < off_leg_mean_share <= 1")  # fmt: skip
        h = self.on_max_height_m
        if h is not None and not self.touch_height_m < h <= self.max_height_m:
            raise ConfigError("contact thresholds: need touch_height_m < on_max_height_m "
                              "<= max_height_m (or None)")  # fmt: skip


class ContactEstimator:
    """Per-foot contact flags [right, left] from implied forces, kinematics and the plan.

    Args:
        points: [m] contact points of [right, left] in the foot frames: (2, n, 2), or a
            pair of (n_right, 2) and (n_left, 2) arrays (kept as the pair).
        thresholds: `ContactThresholds` (None: the defaults).
        weight_n: m |g| of the robot [N], the scale of the flight test (None: no
            flight detection, some foot always stays down).
    """

    def __init__(
        self,
        points: np.ndarray,
        thresholds: ContactThresholds | None = None,
        weight_n: float | None = None,
    ) -> None:
        feet = [np.asarray(p, dtype=float) for p in points]  # foot-frame points
        self.points = np.stack(feet) if feet[0].shape == feet[1].shape else tuple(feet)
        self.th = thresholds or ContactThresholds()
        self.flight_force_n = (
            None if weight_n is None else self.th.flight_force_share * float(weight_n)
        )
        self.state = np.zeros(2, dtype=bool)
        self._low = [0, 0]  # samples in a row with the leg's implied force below "off"
        self._fresh = True
        self._win = np.zeros((2, int(self.th.off_leg_samples)))  # last leg forces while on [N]
        self._on_n = [0, 0]  # samples since the foot switched on

    def reset(self) -> None:
        self._fresh = True
        self.state[:] = False
        self._low = [0, 0]
        self._win[:] = 0.0
        self._on_n = [0, 0]

    def lowest_point_heights(self, feet_pos: np.ndarray, feet_rot: np.ndarray) -> np.ndarray:
        """(2,) height of each foot's lowest contact point above the other foot's [m].

        Args:
            feet_pos: (2, 3) foot origins (any common origin), world axes [m].
            feet_rot: (2, 3, 3) world <- foot rotations.
        """
        z = np.empty(2)
        for i in range(2):
            r = feet_rot[i]
            zs = feet_pos[i, 2] + self.points[i] @ r[2, :2]  # world z of each point
            z[i] = zs.min()
        return z - z[::-1]

    def update(
        self,
        leg_fz: np.ndarray | None,
        heights: np.ndarray,
        planned: np.ndarray,
        ground_force_n: float | None = None,
        loaded_fz: np.ndarray | None = None,
    ) -> np.ndarray:
        """Contact flags (2,) bool for one sample.

        Args:
            leg_fz: (2,) effort-implied normal force per foot [N], or None.
            heights: (2,) from `lowest_point_heights` [m].
            planned: (2,) bool planned contact.
            ground_force_n: |ground force| the dynamics need [N], or None (no flight test).
            loaded_fz: (2,) [N] normal force of each foot in the previous estimate (0 for
                a foot not in contact), or None: the off test of a foot in contact.
        """
        th, s = self.th, self.state
        if self._fresh:
            s[:] = planned
            self._fresh = False
        for i in range(2):
            high = heights[i] > th.max_height_m
            if leg_fz is None:
                if high:
                    s[i] = False
                elif heights[i] < th.touch_height_m:
                    s[i] = True
                else:
                    s[i] = s[i] if heights[1 - i] > th.touch_height_m else bool(planned[i])
                continue
            on, off = ((th.on_planned_n, th.off_planned_n) if planned[i]
                       else (th.on_unplanned_n, th.off_unplanned_n))  # fmt: skip
            self._low[i] = self._low[i] + 1 if leg_fz[i] < off else 0
            k = self._win.shape[1]
            if s[i]:
                self._win[i, self._on_n[i] % k] = leg_fz[i]
                self._on_n[i] += 1
            if high:
                s[i] = False
            elif s[i] and loaded_fz is not None:
                if th.off_leg_rule == "mean":
                    leg_low = (self._on_n[i] >= k
                               and self._win[i].mean() < th.off_leg_mean_share * off)  # fmt: skip
                else:
                    leg_low = self._low[i] >= k
                s[i] = loaded_fz[i] >= th.off_qp_n and not leg_low
            elif leg_fz[i] < off:
                s[i] = False
            elif leg_fz[i] > on and (th.on_max_height_m is None
                                     or heights[i] < th.on_max_height_m):  # fmt: skip
                s[i] = True
        flight = (
            ground_force_n is not None
            and self.flight_force_n is not None
            and ground_force_n < self.flight_force_n
            and (leg_fz is None or max(leg_fz[0], leg_fz[1]) <= th.on_planned_n)
        )
        if flight:
            s[:] = False
        elif not s.any():  # the weight is carried: keep the more loaded / lower foot down
            i = int(np.argmax(leg_fz)) if leg_fz is not None else int(np.argmin(heights))
            s[i] = True
        for i in range(2):
            if not s[i]:
                self._on_n[i] = 0  # the window restarts at the next switch on
        return s.copy()
