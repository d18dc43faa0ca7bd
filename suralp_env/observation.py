"""The observation of `SuralpWalk-v0`: its layout and how a step's samples fill it."""

from __future__ import annotations

import numpy as np

from suralp_env import constants as C

OBSERVATION_TABLE: tuple[tuple[str, int, str, str], ...] = (
    ("accelerometer", 3, "m/s^2", "IMU site frame (specific force, reads +g standing)"),
    ("gyro", 3, "rad/s", "IMU site frame"),
    ("joint_pos", C.N_JOINTS, "rad", "joint encoders, JOINT_NAMES order"),
    ("joint_vel", C.N_JOINTS, "rad/s", "joint encoders"),
    ("gait_clock", 2, "-", "sin, cos of the gait-cycle phase (2 steps per cycle)"),
    ("planned_contact", 2, "-", "planned contact [right, left] as 0/1"),
    ("prev_action", C.N_JOINTS, "-", "previous action in [-1, 1]"),
)
"""(name, size, unit, frame/meaning) of each default observation slice, in order."""

EFFORT_OBSERVATION = ("joint_effort", C.N_JOINTS, "N m", "motor-current effort reading")
"""Inserted after ``joint_vel`` when ``observe_joint_effort=True`` (`EffortModel`)."""

_RAW = ("accelerometer", "gyro", "joint_pos", "joint_vel", "joint_effort")


class ObservationLayout:
    """The slices of the observation vector, with or without the effort reading.

    Attributes:
        table: rows of `OBSERVATION_TABLE` in order (with `EFFORT_OBSERVATION`).
        structure: name -> slice into the observation.
        size: length of the observation.
    """

    def __init__(self, observe_joint_effort: bool) -> None:
        self.table = list(OBSERVATION_TABLE)
        if observe_joint_effort:
            self.table.insert(4, EFFORT_OBSERVATION)
        self.structure: dict[str, slice] = {}
        start = 0
        for name, size, _unit, _frame in self.table:
            self.structure[name] = slice(start, start + size)
            start += size
        self.size = start
        self._raw_keys = [k for k in _RAW if k in self.structure]
        order = [name for name, *_ in self.table]
        if order[len(self._raw_keys) :] != ["gait_clock", "planned_contact", "prev_action"]:
            raise ValueError(f"observation slices out of the order build() fills: {order}")

    def build(
        self,
        raw: dict[str, np.ndarray],
        gait_phase: float,
        planned_contact: np.ndarray,
        prev_action: np.ndarray,
    ) -> np.ndarray:
        """The float32 observation from a step's raw samples (the last row of each),
        the gait phase (0-1 per cycle), the planned contact (2,) and the previous action."""
        return self.fill(raw, self.plan_tail(gait_phase, planned_contact), prev_action)

    def fill(
        self, raw: dict[str, np.ndarray], tail: np.ndarray, prev_action: np.ndarray
    ) -> np.ndarray:
        """`build` from the `plan_tail` of the step's plan sample (which a caller may
        keep: it depends on the plan sample only)."""
        obs = np.empty(self.size, dtype=np.float32)
        # one call filling every slice in order, each value cast to float32 as a slice
        # assignment casts it
        parts = [raw[key][-1] for key in self._raw_keys]
        parts += (tail, prev_action)
        return np.concatenate(parts, out=obs, casting="same_kind")

    def plan_tail(self, gait_phase: float, planned_contact: np.ndarray) -> np.ndarray:
        """The gait clock (sin, cos of 2 pi phase) and planned contact (0/1), float32 (4,)."""
        tail = np.empty(4, dtype=np.float32)
        phase = 2 * np.pi * gait_phase
        tail[:2] = (np.sin(phase), np.cos(phase))
        tail[2:] = planned_contact
        return tail
