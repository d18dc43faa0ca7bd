"""Input samples, output estimates, and their ``.npz`` log formats.

A :class:`Sample` is what the robot measures in one 1 kHz tick; an :class:`Estimate`
what the estimator returns. Logs are ``.npz`` files with one array per field, stacked
over time (keys, shapes and units in ``docs/estimator.md`` and below).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import ShapeError

LOG_FORMAT_VERSION = 1


def _vec(name: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a float array of ``shape`` ("n": any length), else ShapeError."""
    arr = np.asarray(value, dtype=float)
    got = arr.shape
    if len(got) != len(shape):
        raise ShapeError(name, shape, got)
    for e, a in zip(shape, got, strict=True):  # a plain loop: this runs at 1 kHz
        if e != "n" and e != a:
            raise ShapeError(name, shape, got)
    return arr


@dataclass
class Sample:
    """One sensor sample.

    Attributes:
        accelerometer: (3,) [m/s^2] specific force (acceleration minus gravity) in the
            IMU frame; reads (0, 0, +9.81) at rest with the IMU level.
        gyro: (3,) [rad/s] angular velocity in the IMU frame.
        joint_pos: (n,) [rad] encoder angles, in the robot description's joint order.
        contact: (2,) bool [right, left] feet in contact (e.g. from the gait schedule).
        dt_s: time since the previous sample [s], > 0.
        joint_vel: (n,) [rad/s] or None (then differentiated from ``joint_pos``).
        orientation: (4,) unit quaternion wxyz world <- IMU frame, or None; used when
            the config's ``orientation_source`` is "known" (or "auto").
        joint_effort: (n,) [N*m] or None (the joint efforts, e.g. from motor currents;
            used by ``dynamics='effort-aware'`` and by estimated contacts; validated
            like every other field).

    Raises:
        ShapeError: an array has the wrong shape (message names expected and actual).
        ValueError: ``dt_s`` is not > 0 (NaN passes: ``update`` reports it instead).
    """

    accelerometer: np.ndarray
    gyro: np.ndarray
    joint_pos: np.ndarray
    contact: np.ndarray
    dt_s: float
    joint_vel: np.ndarray | None = None
    orientation: np.ndarray | None = None
    joint_effort: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.accelerometer = _vec("accelerometer", self.accelerometer, (3,))
        self.gyro = _vec("gyro", self.gyro, (3,))
        self.joint_pos = _vec("joint_pos", self.joint_pos, ("n",))
        n = self.joint_pos.shape[0]
        if self.joint_vel is not None:
            self.joint_vel = _vec("joint_vel", self.joint_vel, (n,))
        if self.joint_effort is not None:
            self.joint_effort = _vec("joint_effort", self.joint_effort, (n,))
        if self.orientation is not None:
            self.orientation = _vec("orientation", self.orientation, (4,))
        c = np.asarray(self.contact)
        if c.shape != (2,):
            raise ShapeError("contact", (2,), c.shape)
        self.contact = c.astype(bool)
        self.dt_s = float(self.dt_s)
        if self.dt_s <= 0:
            raise ValueError(f"dt_s must be > 0 s, got {self.dt_s}")

    def first_non_finite(self) -> str | None:
        """Name of the first field holding NaN or inf, or None if all are finite."""
        for name in _ARRAY_FIELDS:
            v = getattr(self, name)
            if v is not None and not np.isfinite(v).all():
                return name
        if not np.isfinite(self.dt_s):
            return "dt_s"
        return None

    def problem(self, limits: InputLimits) -> str | None:
        """Why this sample cannot be used, or None: the first field (in `_ARRAY_FIELDS`
        order, then ``dt_s``) holding NaN/inf or a value outside ``limits``."""
        for name in _ARRAY_FIELDS:
            v = getattr(self, name)
            if v is None:
                continue
            vals = v.tolist()
            if not math.isfinite(sum(vals)) and not np.isfinite(v).all():
                return non_finite_reason(name)  # (a finite sum that overflows: below)
            if name == "orientation":
                norm = math.sqrt(sum(x * x for x in vals))
                if abs(norm - 1.0) > limits.orientation_norm_tol:
                    return implausible_reason(name, norm, limits)
                continue
            big = max(map(abs, vals)) if vals else 0.0
            if big > getattr(limits, name):
                return implausible_reason(name, big, limits)
        if not math.isfinite(self.dt_s):
            return non_finite_reason("dt_s")
        if not limits.min_dt_s <= self.dt_s <= limits.max_dt_s:
            return implausible_reason("dt_s", self.dt_s, limits)
        return None


def non_finite_reason(name: str) -> str:
    """The ``reason`` of a sample whose field ``name`` holds NaN or inf."""
    return f"non-finite {name} in sample"


def implausible_reason(name: str, value: float, limits: InputLimits) -> str:
    """The ``reason`` of a sample whose field ``name`` is beyond ``limits``: ``value`` is
    the largest |component|, |q| for ``orientation``, the step for ``dt_s``."""
    if name == "orientation":
        return (f"implausible orientation in sample: |q| = {value:.3g}, not within "
                f"{limits.orientation_norm_tol} of 1")  # fmt: skip
    if name == "dt_s":
        return (f"implausible dt_s in sample: {value:.3g} s outside "
                f"[{limits.min_dt_s:.3g}, {limits.max_dt_s:.3g}] s")  # fmt: skip
    lim = getattr(limits, name)
    return f"implausible {name} in sample: |value| {value:.3g} > limit {lim:.3g}"


FOOT_NAMES = ("right", "left")


def high_foot_note(i: int, height_m: float, max_height_m: float) -> str:
    """The ``reason`` note of foot ``i`` flagged in contact but ``height_m`` above the
    other foot (more than ``max_height_m``): treated as unloaded."""
    return (f"{FOOT_NAMES[i]} foot flagged in contact but {height_m:.3f} m above the "
            f"{FOOT_NAMES[1 - i]} foot (> {max_height_m} m): unloaded")  # fmt: skip


def unloaded_note(i: int) -> str:
    """The ``reason`` note of foot ``i`` flagged in contact that QP 1 leaves unloaded."""
    return f"{FOOT_NAMES[i]} foot flagged in contact but unloaded"


_ARRAY_FIELDS = ("accelerometer", "gyro", "joint_pos", "joint_vel", "joint_effort", "orientation")
"""Every array field of a `Sample` that can hold a bad number (``contact`` is bool)."""


@dataclass(frozen=True)
class InputLimits:
    """What a sample may hold: beyond these a reading is a glitch, not a measurement.

    A sample outside them is treated like one holding NaN: the previous estimate is
    returned with ``found=False`` and a reason naming the field, and no filter state
    moves. The defaults are far beyond any real IMU, encoder or motor (a MEMS IMU
    saturates at ~16 g and ~35 rad/s) yet keep every product inside the estimator
    finite (a 1e-5 s step into 1e3 rad/s of joint-velocity change is 1e8 rad/s^2).

    Attributes:
        accelerometer: largest |component| [m/s^2] (1e3: ~100 g).
        gyro: largest |component| [rad/s].
        joint_pos: largest |angle| [rad] (or [m] for slide joints).
        joint_vel: largest |velocity| [rad/s].
        joint_effort: largest |effort| [N*m].
        orientation_norm_tol: a known orientation's |q| must be within this of 1.
        min_dt_s, max_dt_s: the range of ``dt_s`` [s].
    """

    accelerometer: float = 1e3
    gyro: float = 1e2
    joint_pos: float = 1e2
    joint_vel: float = 1e3
    joint_effort: float = 1e5
    orientation_norm_tol: float = 0.1
    min_dt_s: float = 1e-5
    max_dt_s: float = 1.0

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"InputLimits.{name} must be finite and > 0, got {v}")
        if self.min_dt_s >= self.max_dt_s:
            raise ValueError("InputLimits: need min_dt_s < max_dt_s")


@dataclass
class Estimate:
    """Result of one ``update``. Rows/blocks are ordered [right, left].

    Attributes:
        force_in_world: (2,3) [N] ground reaction force on each foot, world axes.
        moment_in_world: (2,3) [N*m] its moment about the foot-frame origin, world axes.
        force_in_foot: (2,3) [N] the same force in each foot's frame.
        moment_in_foot: (2,3) [N*m] the same moment in each foot's frame.
        cop_in_foot: (4,) [m] [x_R, y_R, x_L, y_L]; 0 for an unloaded foot.
        corner_forces: (n_right + n_left,) [N] raw QP 2 normal forces [right corners,
            left corners] (2n when both feet have n contact points).
        corner_forces_smoothed: the same [N] after the per-corner Kalman smoother.
        contact: (2,) bool contact flags used.
        target_wrench: (6,) [N, N*m] wrench the ground must supply: force (world) and
            moment about the CoM (world axes), the ``d`` of eq. (4).
        active_constraints: names of the inequality rows active at the QP solutions,
            e.g. ``"R.friction_x+"``, ``"L.corner3>=0"``.
        violated_constraints: constraints the solution violates (only the
            pseudo-inverse baseline can), e.g. ``"R.fz>=0"``, ``"R.cop_in_hull"``.
        found: True if every QP was solved (or none was needed).
        reason: ``"ok"`` or why not / what was special (e.g. ``"no foot in contact"``).
        solve_time_us: time in the QP solvers [us].
        update_time_us: wall time of the whole ``update`` call [us].
    """

    force_in_world: np.ndarray
    moment_in_world: np.ndarray
    force_in_foot: np.ndarray
    moment_in_foot: np.ndarray
    cop_in_foot: np.ndarray
    corner_forces: np.ndarray
    corner_forces_smoothed: np.ndarray
    contact: np.ndarray
    target_wrench: np.ndarray
    active_constraints: tuple[str, ...] = ()
    violated_constraints: tuple[str, ...] = ()
    found: bool = True
    reason: str = "ok"
    solve_time_us: float = 0.0
    update_time_us: float = 0.0

    @classmethod
    def zeros(
        cls, n_corners: int | tuple[int, int], reason: str = "no estimate yet",
        found: bool = False,
    ) -> Estimate:  # fmt: skip
        """An all-zero estimate for ``n_corners`` contact points per foot, or per foot
        (n_right, n_left)."""
        z = np.zeros
        k = 2 * n_corners if isinstance(n_corners, int) else int(sum(n_corners))
        return cls(
            z((2, 3)), z((2, 3)), z((2, 3)), z((2, 3)), z(4), z(k), z(k),
            np.zeros(2, dtype=bool), z(6), found=found, reason=reason,
        )  # fmt: skip


_SAMPLE_KEYS = ("accelerometer", "gyro", "joint_pos", "contact", "dt_s")
_OPTIONAL_KEYS = ("joint_vel", "orientation", "joint_effort")
_ESTIMATE_ARRAYS = (
    "force_in_world", "moment_in_world", "force_in_foot", "moment_in_foot", "cop_in_foot",
    "corner_forces", "corner_forces_smoothed", "contact", "target_wrench",
)  # fmt: skip


@dataclass
class SampleLog:
    """A recorded sequence of samples (see :func:`save_samples`)."""

    samples: list[Sample]
    joint_names: tuple[str, ...] | None = None
    meta: dict = field(default_factory=dict)


def save_samples(
    path: str | os.PathLike,
    samples: Sequence[Sample],
    *,
    joint_names: Sequence[str] | None = None,
    **extra: np.ndarray,
) -> None:
    """Write ``samples`` (length T) as an ``.npz`` log.

    Keys: ``accelerometer`` (T,3) m/s^2, ``gyro`` (T,3) rad/s, ``joint_pos`` (T,n) rad,
    ``contact`` (T,2) bool, ``dt_s`` (T,) s; if every sample has them ``joint_vel``
    (T,n) rad/s, ``orientation`` (T,4) wxyz, ``joint_effort`` (T,n) N*m; plus
    ``format_version`` () int, ``joint_names`` (n,) str if given, and any ``extra``
    arrays (e.g. ``time_s``, ground truth) saved under their own keys.
    """
    if not samples:
        raise ValueError("no samples to save")
    arrays: dict[str, np.ndarray] = {
        k: np.stack([np.asarray(getattr(s, k)) for s in samples]) for k in _SAMPLE_KEYS
    }
    for k in _OPTIONAL_KEYS:
        vals = [getattr(s, k) for s in samples]
        if all(v is not None for v in vals):
            arrays[k] = np.stack(vals)
    arrays["format_version"] = np.array(LOG_FORMAT_VERSION)
    if joint_names is not None:
        arrays["joint_names"] = np.array(list(joint_names), dtype=str)
    clash = set(extra) & set(arrays)
    if clash:
        raise ValueError(f"extra keys clash with log keys: {sorted(clash)}")
    np.savez_compressed(path, **arrays, **extra)


def load_samples(path: str | os.PathLike) -> SampleLog:
    """Read an ``.npz`` log written by :func:`save_samples` (or by any tool following the
    same keys); unknown keys land in ``SampleLog.meta``.

    Raises:
        ShapeError: a key has the wrong shape; KeyError: a required key is missing.
    """
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    missing = [k for k in _SAMPLE_KEYS if k not in data]
    if missing:
        raise KeyError(f"log {os.fspath(path)!r} misses keys {missing}")
    t = data["dt_s"].shape[0]
    for k in _SAMPLE_KEYS + _OPTIONAL_KEYS:
        if k in data and data[k].shape[0] != t:
            raise ShapeError(k, (t, "..."), data[k].shape)
    opt = {k: data[k] for k in _OPTIONAL_KEYS if k in data}
    samples = [
        Sample(
            accelerometer=data["accelerometer"][i],
            gyro=data["gyro"][i],
            joint_pos=data["joint_pos"][i],
            contact=data["contact"][i],
            dt_s=float(data["dt_s"][i]),
            **{k: v[i] for k, v in opt.items()},
        )
        for i in range(t)
    ]
    names = tuple(str(n) for n in data["joint_names"]) if "joint_names" in data else None
    used = set(_SAMPLE_KEYS) | set(_OPTIONAL_KEYS) | {"joint_names"}
    meta = {k: v for k, v in data.items() if k not in used}
    return SampleLog(samples, names, meta)


def save_estimates(path: str | os.PathLike, estimates: Sequence[Estimate]) -> None:
    """Write ``estimates`` (length T) as ``.npz``: every array field of :class:`Estimate`
    stacked over time (e.g. ``corner_forces`` (T,2n) N, ``cop_in_foot`` (T,4) m), plus
    ``found`` (T,) bool, ``reason`` (T,) str, ``solve_time_us`` and ``update_time_us``
    (T,) us."""
    arrays = {k: np.stack([getattr(e, k) for e in estimates]) for k in _ESTIMATE_ARRAYS}
    arrays["found"] = np.array([e.found for e in estimates], dtype=bool)
    arrays["reason"] = np.array([e.reason for e in estimates], dtype=str)
    arrays["solve_time_us"] = np.array([e.solve_time_us for e in estimates])
    arrays["update_time_us"] = np.array([e.update_time_us for e in estimates])
    arrays["format_version"] = np.array(LOG_FORMAT_VERSION)
    np.savez_compressed(path, **arrays)


def load_estimates(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Arrays of an estimates ``.npz`` (see :func:`save_estimates`), keyed by name."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
