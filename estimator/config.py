"""Estimator configuration and its named presets."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from .contact import ContactThresholds
from .errors import ConfigError
from .sample import InputLimits

_CHOICES = {
    "dynamics": ("com", "inverse-dynamics", "effort-aware"),
    "contact_source": ("plan", "estimated"),
    "orientation_source": ("filter", "known", "auto"),
    "qp1_constraints": ("pyramid-cop", "cwc"),
    "qp2_mode": ("weighted", "scaled", "exact"),
    "method": ("qp", "pinv"),
    "core": ("auto", "compiled", "python"),
}


@dataclass(frozen=True)
class EstimatorConfig:
    """Every tunable of :class:`~estimator.pipeline.ContactForceEstimator`.

    Attributes:
        dynamics: ``"com"`` (paper: ``m (c_ddot - g)`` = mass times the accelerometer in
            world axes, ``H_dot = 0``), ``"inverse-dynamics"`` (floating-base inverse
            dynamics, MuJoCo kinematics only) or ``"effort-aware"`` (inverse dynamics plus
            the stance legs' joint-effort rows in one weighted least squares, ``effort.py``;
            needs ``Sample.joint_effort``).
        effort_sigma_nm, base_force_sigma_n, base_moment_sigma_nm: noise of the
            effort rows [N*m] (one value or a tuple, one per joint) and of the
            free-joint force [N] / moment [N*m] rows, the inverse row weights of the
            effort-aware least squares; None (default) scales them to the robot
            (``scaling.py``: 1/300 of each actuator's force limit; 0.45% of m g,
            0.18% of m g x 1 m).
        external_force_sigma_n: effort-aware only: prior std [N] per world axis of an
            unknown external force at the root body's CoM (a push on the trunk),
            eliminated from the least squares in closed form (``effort.py``); 0: none
            (the default), None: scaled to the robot (10 N at SURALP's 1118 N weight,
            ``scaling.py``; the ``effort-aware`` preset).
        contact_source: ``"plan"`` (``Sample.contact``, the gait schedule) or
            ``"estimated"`` (``contact.py``: effort-implied loads if the sample has
            efforts, foot heights, the schedule as a prior).
        contact_thresholds: a :class:`~estimator.contact.ContactThresholds` or None
            (its defaults scaled to the robot's weight and foot length, ``scaling.py``);
            its ``max_height_m`` also bounds how high above the other foot a foot
            flagged in contact may be (higher: treated as unloaded), for every
            contact source.
        input_limits: a :class:`~estimator.sample.InputLimits` or None (its defaults):
            a sample beyond them is held like a NaN one.
        orientation_source: ``"filter"`` (Mahony filter on gyro + accelerometer),
            ``"known"`` (``Sample.orientation``, required), ``"auto"`` (known if given).
        mahony_kp: [1/s], mahony_ki: [1/s^2] filter gains; mahony_accel_gate: relative
            deviation of |a| from |g| above which the accelerometer is ignored.
        qp1_weight: W = qp1_weight * I in QP 1.
        qp1_constraints: ``"pyramid-cop"`` (paper (9)+(10), CoP in the contact hull) or
            ``"cwc"`` (full contact wrench cone of a rectangular foot, yaw bounds too).
        symmetric_cop_box: paper's literal (9), a +-delta/2 box about the foot origin
            (correction 3 undone); cop_box_size_m: (delta_x, delta_y) [m] for it
            (None: the contact points' extent).
        literal_cost: paper's (13) without the factor 2 (correction 1 undone).
        paper_cop_sign: paper's (14) CoP = (M_y/F_z, -M_x/F_z) (correction 2 undone).
        swing_as_equalities: keep the swing foot's variables zeroed by equalities
            (correction 6 undone).
        qp2_mode: ``"weighted"`` (paper), ``"scaled"`` or ``"exact"`` (correction 7).
        qp2_weight: w of QP 2.
        project_cop_into_hull: move a CoP outside the contact hull onto it before QP 2.
        ds_com_share_weight: the paper's suggestion for the DS/SS transitions: in double
            support, a prior that the vertical load splits as the CoM's ground
            projection lies between the feet (0: off). Centroidal QP 1 only.
        qp2_fast_path: try QP 2's equality-constrained minimiser first (one precomputed
            linear map); if no corner force is negative it is the QP's exact solution,
            else the solver runs.
        method: ``"qp"`` or ``"pinv"`` (the pseudo-inverse baseline of ref. [18]: both
            stages unconstrained; violations reported in the estimate).
        solver: ``"daqp"``, ``"osqp"`` (persistent) or ``"qpsolvers:<backend>"``.
        kalman_q: [N^2], kalman_r: [N^2], kalman_p0: [N^2] of the corner smoother;
            ``kalman_p0`` 0 (the paper's zero start, trusted) or ``math.inf`` (no
            prior: the first estimate is the state; the ``effort-aware`` preset's, as a
            zero start contradicts a standing robot's weight for its first ~10 samples).
        joint_acc_cutoff_hz, angular_acc_cutoff_hz: [Hz] low-pass cut-offs of the
            differentiated encoder velocities and gyro (inverse dynamics only); 0 for
            none; None (default): scaled to the robot's legs
            (`scaling.differentiation_cutoff_hz`: 40 Hz on SURALP).
        min_force_n: [N] below this a foot counts as unloaded (CoP and corners 0).
        violation_tol: tolerance for reporting violated constraints [N, N*m].
        core: ``"auto"`` (default: the numba-compiled core, ``compiled.py``, where it
            supports the configuration, else the Python pipeline), ``"compiled"``
            (required: ConfigError if unsupported) or ``"python"`` (the readable
            reference implementation, ``pipeline.py``).
    """

    dynamics: str = "com"
    effort_sigma_nm: float | tuple[float, ...] | None = None
    base_force_sigma_n: float | None = None
    base_moment_sigma_nm: float | None = None
    external_force_sigma_n: float | None = 0.0
    contact_source: str = "plan"
    contact_thresholds: ContactThresholds | None = None
    input_limits: InputLimits | None = None
    orientation_source: str = "filter"
    mahony_kp: float = 0.5
    mahony_ki: float = 0.01
    mahony_accel_gate: float = 0.3
    qp1_weight: float = 0.01
    qp1_constraints: str = "pyramid-cop"
    symmetric_cop_box: bool = False
    cop_box_size_m: tuple[float, float] | None = None
    literal_cost: bool = False
    paper_cop_sign: bool = False
    swing_as_equalities: bool = False
    qp2_mode: str = "weighted"
    qp2_weight: float = 0.01
    project_cop_into_hull: bool = True
    ds_com_share_weight: float = 0.0
    qp2_fast_path: bool = True
    method: str = "qp"
    solver: str = "daqp"
    kalman_q: float = 1.0
    kalman_r: float = 100.0
    kalman_p0: float = 0.0
    joint_acc_cutoff_hz: float | None = None
    angular_acc_cutoff_hz: float | None = None
    min_force_n: float = 1e-6
    violation_tol: float = 1e-6
    core: str = "auto"

    def __post_init__(self) -> None:
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{name}={getattr(self, name)!r}: expected one of {allowed}")
        for name in ("qp1_weight", "qp2_weight", "kalman_r"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("joint_acc_cutoff_hz", "angular_acc_cutoff_hz"):
            v = getattr(self, name)
            if v is not None and not v >= 0:
                raise ConfigError(f"{name} must be >= 0 (0: no low-pass) or None, got {v}")

    @classmethod
    def preset(cls, name: str, **overrides) -> EstimatorConfig:
        """A named preset, with fields overridden by keyword.

        Presets:
            ``"paper"``: the paper's pipeline with the corrected maths: accelerometer as
                ``c_ddot - g``, ``H_dot = 0``, pyramid + CoP in the contact hull,
                W = 0.01 I in both QPs, the paper's weighted QP 2, Kalman smoothing.
            ``"full-dynamics"``: floating-base inverse dynamics for the ground wrench,
                W = 1e-4 I in QP 1, exact (unbiased) QP 2.
            ``"effort-aware"``: full dynamics plus the joint-effort rows (beyond the
                paper: resolves double support), estimated contacts, a lighter
                Kalman smoothing (Q = 100 N^2), an unknown push on the trunk allowed
                for (``external_force_sigma_n`` = 10 N).
        """
        if name not in PRESETS:
            raise ConfigError(f"unknown preset {name!r}; expected one of {sorted(PRESETS)}")
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise ConfigError(f"unknown config fields {sorted(unknown)}")
        return replace(PRESETS[name], **overrides)


PRESETS: dict[str, EstimatorConfig] = {
    "paper": EstimatorConfig(),
    "full-dynamics": EstimatorConfig(
        dynamics="inverse-dynamics", qp1_weight=1e-4, qp2_mode="exact", qp2_weight=0.01
    ),
    "effort-aware": EstimatorConfig(
        dynamics="effort-aware",
        qp1_weight=1e-6,
        qp2_mode="exact",
        qp2_weight=0.01,
        contact_source="estimated",
        kalman_q=100.0,
        kalman_p0=math.inf,
        external_force_sigma_n=None,
    ),  # fmt: skip
}
