"""The contact-force estimator: IMU + encoders -> foot wrenches, CoP, corner forces.

Per sample: orientation (filter or known) -> ground wrench d (``m (c_ddot - g)`` from
the accelerometer with ``H_dot = 0``, or inverse dynamics) -> foot poses relative to the
CoM (forward kinematics) -> QP 1 (foot wrenches) -> CoP ``(-M_y/F_z, M_x/F_z)`` in the
foot frame -> QP 2 per foot (corner normal forces) -> per-corner Kalman smoothing.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import mujoco
import numpy as np

from . import scaling
from .batch import EstimateBatch
from .config import EstimatorConfig
from .constraints import foot_constraints
from .contact import ContactEstimator
from .dynamics import InverseDynamicsWrench
from .effort import EffortRows
from .errors import ConfigError, EstimatorWarning, MissingInputError, ShapeError
from .feet import FeetGeometry, check_flags
from .feet import com_share_left as _com_share_left  # noqa: F401  (its old home)
from .kalman import CornerKalman
from .orientation import MahonyFilter
from .qp import CornerForceQP, FootWrenchQP
from .robot import MujocoKinematics, RobotDescription
from .sample import Estimate, InputLimits, Sample
from .solvers import make_solver
from .stages import corner_forces, foot_cops, foot_wrenches
from .views import RebindsViews

_NO_EFFORT = ("dynamics='effort-aware' needs joint_effort in every sample (got None); give "
              "the joint efforts [N*m], or use the 'paper' / 'full-dynamics' preset")  # fmt: skip


class ContactForceEstimator(RebindsViews):
    """Estimates contact wrenches and corner normal forces from IMU + encoder samples.

    Args:
        robot: the :class:`RobotDescription` (mass, contact points, friction, gravity,
            kinematics).
        config: an :class:`EstimatorConfig`, e.g. ``EstimatorConfig.preset("paper")``
            (the default).

    Use :meth:`update` once per sample (in time order) and :meth:`reset` between runs.
    Bad shapes raise :class:`~estimator.errors.ShapeError`; an ``effort-aware``
    estimator given a sample without ``joint_effort`` raises
    :class:`~estimator.errors.MissingInputError`. A sample holding NaN or inf in any
    field, or a value beyond the config's `InputLimits`, or without the ``orientation``
    that ``orientation_source='known'`` needs, returns the previous
    estimate with ``found=False`` and a reason naming the field, and leaves every filter
    state as if the sample had never come. A failed QP or a non-finite result (warned,
    never raised) also returns the previous estimate with ``found=False``; the Kalman
    smoother is not advanced, the orientation, differentiation and contact filters
    (which the valid sample fed) are.

    A foot flagged in contact whose lowest contact point is more than
    ``ContactThresholds.max_height_m`` above the other foot's is treated as unloaded
    (``reason`` says so). Flight, no foot left flagged or every flagged foot unloaded
    by QP 1, gives zero wrenches, ``found=True`` and ``reason="flight"``.
    """

    def __init__(self, robot: RobotDescription, config: EstimatorConfig | None = None) -> None:
        self.robot = robot
        self.config = cfg = config if config is not None else EstimatorConfig.preset("paper")
        pts = robot.foot_points
        self.feet = feet = FeetGeometry(pts)
        self.corner_counts = feet.counts
        # per-foot count; None when the feet differ (`corner_counts` holds both)
        self.n_corners = feet.counts[0] if feet.counts[0] == feet.counts[1] else None
        box = None
        if cfg.symmetric_cop_box:
            ext = feet.extent()
            box = tuple(cfg.cop_box_size_m) if cfg.cop_box_size_m else (ext[0], ext[1])
        rows = foot_constraints(pts[0], robot.friction, cfg.qp1_constraints, box)
        if not np.array_equal(pts[0], pts[1]):  # feet that differ: one row set per foot
            rows = (rows, foot_constraints(pts[1], robot.friction, cfg.qp1_constraints, box))
        self.qp1 = FootWrenchQP(
            rows, cfg.qp1_weight, literal_cost=cfg.literal_cost,
            swing_as_equalities=cfg.swing_as_equalities,
        )  # fmt: skip
        self.qp2 = CornerForceQP(pts, cfg.qp2_mode, cfg.qp2_weight)
        self._hulls = feet.hulls  # (read by the compiled core)
        self.solver = make_solver(cfg.solver)
        self.orientation = MahonyFilter(
            cfg.mahony_kp, cfg.mahony_ki, float(np.linalg.norm(robot.gravity)),
            cfg.mahony_accel_gate,
        )  # fmt: skip
        self.kalman = CornerKalman(feet.total, cfg.kalman_q, cfg.kalman_r, cfg.kalman_p0)
        self.dynamics: InverseDynamicsWrench | None = None
        self.effort_rows: EffortRows | None = None
        needs_id = cfg.dynamics != "com" or cfg.contact_source == "estimated"
        if needs_id and isinstance(robot.kinematics, MujocoKinematics):
            self.dynamics = InverseDynamicsWrench(
                robot.kinematics,
                scaling.differentiation_cutoff_hz(robot, cfg.joint_acc_cutoff_hz),
                scaling.differentiation_cutoff_hz(robot, cfg.angular_acc_cutoff_hz),
            )
            self.effort_rows = EffortRows(
                self.dynamics, *scaling.effort_row_sigmas(robot, cfg),
                scaling.external_force_sigma(robot.weight_n, cfg.external_force_sigma_n),
            )  # fmt: skip
        elif cfg.dynamics != "com":
            raise ConfigError(f"dynamics={cfg.dynamics!r} needs MujocoKinematics")
        self.contact_estimator = ContactEstimator(
            robot.contact_points,
            cfg.contact_thresholds
            or scaling.contact_thresholds(robot.weight_n, robot.foot_length_m),
            weight_n=robot.weight_n,
        )
        self.max_flag_height_m = self.contact_estimator.th.max_height_m
        self._limits = cfg.input_limits if cfg.input_limits is not None else InputLimits()
        self.n_joints = int(robot.kinematics.n_joints)
        self._rot9 = np.empty(9)
        self._quat = np.empty(4)
        self._target = np.zeros(6)
        self._bind_views()
        self.core = self._make_core()  # the compiled core, or None (core_unsupported: why)
        self.reset()

    _VIEWS = ("_force3",)

    def _make_core(self):
        """The compiled core where it runs this estimator; None on the Python path
        (``core="python"``, or a configuration ``compiled.supported`` refuses:
        ``core_unsupported`` says why)."""
        if self.config.core == "python":
            self._last_batch = None
            self.core_unsupported = "core='python'"
            return None
        from .compiled import make_core  # imports numba: only when a core may be built

        return make_core(self)

    def _bind_views(self) -> None:
        self._force3 = self._target[:3]  # a view, written in place
        if getattr(self, "core", None) is not None:  # after a copy: the core's table too
            self.core._bind()

    def reset(self) -> None:
        """Forget all filter state (orientation, differentiation, Kalman, last estimate)."""
        self.orientation.reset()
        self.kalman.reset()
        self.contact_estimator.reset()
        if self.dynamics is not None:
            self.dynamics.reset()
        if self.core is not None:
            self.core.reset()
        self.last = Estimate.zeros(self.corner_counts)

    # --------------------------------------------------------------- compiled
    @property
    def last(self) -> Estimate:
        """The last successful estimate (what a held sample returns)."""
        if self._last_batch is not None:
            batch, i = self._last_batch
            self._last, self._last_batch = batch.estimate(i), None
        return self._last

    @last.setter
    def last(self, est: Estimate) -> None:
        self._last, self._last_batch = est, None

    def update_arrays(
        self, accelerometer, gyro, joint_pos, contact, dt_s, joint_vel=None,
        orientation=None, joint_effort=None, *, warn: bool = True,
    ) -> EstimateBatch:  # fmt: skip
        """Estimate k samples in one compiled call (a control step's substeps).

        The estimates of k calls of :meth:`update`, with no `Sample` or `Estimate` built.

        Args:
            accelerometer, gyro: (k, 3) [m/s^2], [rad/s] IMU frame.
            joint_pos: (k, n_joints) [rad]. contact: (k, 2) bool [right, left].
            dt_s: [s] one value or (k,). joint_vel, joint_effort: (k, n_joints) or None.
            orientation: (k, 4) wxyz or None.
            warn: an `EstimatorWarning` per failed solve or non-finite result, as
                `update` gives; False: the batch's ``found``/``reason`` only.

        Returns:
            an `EstimateBatch` (arrays with a leading sample axis).

        Raises:
            ConfigError: the configuration runs on the Python path (``core``).
            ShapeError: an array of the wrong shape.
            MissingInputError: ``effort-aware`` and ``joint_effort`` None.
        """
        if self.config.dynamics == "effort-aware" and joint_effort is None:
            raise MissingInputError(_NO_EFFORT)
        if self.core is None:
            raise ConfigError("update_arrays needs the compiled core (config core='python' "
                              f"or unsupported: {self.core_unsupported})")  # fmt: skip
        batch = self.core.update_arrays(accelerometer, gyro, joint_pos, contact, dt_s,
                                        joint_vel, orientation, joint_effort, warn)  # fmt: skip
        if not batch.failures:
            self._last_batch = (batch, batch.k - 1)
        else:
            ok = np.flatnonzero(batch.found)
            if ok.size:
                self._last_batch = (batch, int(ok[-1]))
        return batch

    # ------------------------------------------------------------------ update
    def update(self, sample: Sample) -> Estimate:
        """Estimate for one sample.

        Stages: validate -> orientation -> kinematics -> ground wrench (`_target`) ->
        contact flags (`_contact_flags`, `_check_flags`) -> QP 1 (`_foot_wrenches`) ->
        CoPs (`_cops`) -> QP 2 or the pseudo-inverse (`_corner_forces`) -> smoothing.

        Args:
            sample: a :class:`Sample` with ``joint_pos`` of shape (n_joints,).

        Returns:
            an :class:`Estimate` (shapes, frames, units documented there).

        Raises:
            ShapeError: the sample's joint arrays do not match the robot's joint count.
            MissingInputError: ``dynamics='effort-aware'`` and no ``joint_effort`` in the
                sample (a caller's mistake, not a sensor glitch: a glitch is NaN).
        """
        core = self.core
        if core is not None:  # the same checks and stages, compiled (and the checks above)
            return core.update(sample)
        nj = self.n_joints
        if sample.joint_pos.shape != (nj,):
            raise ShapeError("joint_pos", (nj,), sample.joint_pos.shape)
        if sample.joint_effort is None and self.config.dynamics == "effort-aware":
            raise MissingInputError(_NO_EFFORT)
        t0 = time.perf_counter()
        bad = sample.problem(self._limits)
        if bad is not None:
            return self._hold(bad, t0)
        quat = self._orientation(sample)  # the first call that moves a filter state
        if quat is None:
            return self._hold("no orientation in sample (orientation_source='known')", t0)
        kin = self.robot.kinematics.forward(quat, sample.joint_pos)
        target = self._target_wrench(sample, quat)
        rows = None
        if self.effort_rows is not None and sample.joint_effort is not None:
            rows = self.effort_rows.build(sample.joint_effort)
        heights = self.contact_estimator.lowest_point_heights(kin.feet_pos_rel_com, kin.feet_rot)
        flags = self._contact_flags(sample.contact, rows, target, heights)
        contact, notes = check_flags(flags, heights, self.max_flag_height_m)
        wrench_f = np.zeros((2, 6))  # foot-frame [F, M] per foot
        cop = np.zeros(4)
        corners = np.zeros(self.feet.total)
        active: list[str] = []
        violated: list[str] = []
        solve_us = 0.0
        loaded: list[int] = []
        if contact[0] or contact[1]:
            x, feet, solve_us, failed = foot_wrenches(self, contact, kin, target, rows, active)
            if failed:
                return self._fail(failed, t0)
            loaded = foot_cops(self, contact, x, feet, wrench_f, cop, notes, violated)
            if loaded:
                us, failed = corner_forces(self, loaded, wrench_f, cop, corners, active,
                                                 violated)  # fmt: skip
                if failed:
                    return self._fail(failed, t0)
                solve_us += us
        if not loaded:  # no foot flagged, or every flagged foot unloaded: nothing pushes
            wrench_f[:] = 0.0
            contact = (False, False)
        reason = "flight" if not loaded else ("; ".join(notes) if notes else "ok")
        if not math.isfinite(sum(corners.tolist()) + sum(target.tolist()) + sum(cop.tolist())):
            return self._fail("non-finite result (corner forces, CoP or ground wrench)", t0)
        smoothed = self.kalman.update(corners)
        # rows (R_i F_i)^T and (R_i M_i)^T in one call
        world = np.matmul(wrench_f.reshape(2, 2, 3), kin.feet_rot.transpose(0, 2, 1))
        est = Estimate(
            force_in_world=world[:, 0], moment_in_world=world[:, 1],
            force_in_foot=wrench_f[:, :3], moment_in_foot=wrench_f[:, 3:], cop_in_foot=cop,
            corner_forces=corners, corner_forces_smoothed=smoothed.copy(),
            contact=np.array(contact), target_wrench=target.copy(),
            active_constraints=tuple(active), violated_constraints=tuple(violated),
            found=True, reason=reason, solve_time_us=solve_us,
            update_time_us=(time.perf_counter() - t0) * 1e6,
        )  # fmt: skip
        self.last = est
        return est

    # ----------------------------------------------------------------- stages
    def _target_wrench(self, sample: Sample, quat: np.ndarray) -> np.ndarray:
        """The ground wrench d (6,) [N, N*m] world axes: ``m R a_imu`` with ``H_dot = 0``
        (``dynamics='com'``) or inverse dynamics. Feeds the differentiation filters
        whenever the estimator has inverse dynamics (the contact estimator needs them)."""
        target = self._target
        if self.dynamics is not None:
            mujoco.mju_quat2Mat(self._rot9, quat)
            id_target = self.dynamics.target(
                quat, self._rot9.reshape(3, 3), sample.gyro, sample.accelerometer,
                sample.joint_pos, sample.joint_vel, sample.dt_s, self.robot.gravity,
            )  # fmt: skip
        if self.config.dynamics == "com":  # m (c_ddot - g) = m R a_imu, H_dot = 0
            mujoco.mju_rotVecQuat(self._force3, sample.accelerometer, quat)
            self._force3 *= self.robot.mass
            target[3:] = 0.0
        else:
            target[:] = id_target
        return target

    def _contact_flags(
        self, flags: np.ndarray, rows, target: np.ndarray, heights: np.ndarray
    ) -> np.ndarray:
        """Contact flags (2,) bool: the sample's (``contact_source='plan'``) or the
        contact estimator's, fed the legs' implied forces, the feet heights (2,) [m], the
        ground force |d[:3]| [N] and (``effort-aware``) the last estimate's foot loads,
        once there is one (before, the all-zero placeholder would unflag every foot)."""
        if self.config.contact_source != "estimated":
            return flags
        leg_fz = self.effort_rows.leg_wrenches()[:, 2] if rows is not None else None
        ground = math.sqrt(float(target[:3] @ target[:3]))
        loaded = None
        if self.config.dynamics == "effort-aware" and self.last.found:
            loaded = self.last.force_in_foot[:, 2]
        return self.contact_estimator.update(
            leg_fz, heights, flags, ground_force_n=ground, loaded_fz=loaded
        )

    def _orientation(self, sample: Sample) -> np.ndarray | None:
        src = self.config.orientation_source
        if src == "known" or (src == "auto" and sample.orientation is not None):
            if sample.orientation is None:
                return None
            q = self._quat
            q[:] = sample.orientation
            norm = math.sqrt(float(q @ q))
            if norm < 1e-9:
                return None
            q /= norm
            return q
        return self.orientation.update(sample.gyro, sample.accelerometer, sample.dt_s)

    def _hold(self, reason: str, t0: float) -> Estimate:
        """The previous estimate with ``found=False``; no state was touched."""
        return dataclasses.replace(
            self.last, found=False, reason=reason, solve_time_us=0.0,
            update_time_us=(time.perf_counter() - t0) * 1e6,
        )  # fmt: skip

    def _fail(self, reason: str, t0: float) -> Estimate:
        warnings.warn(f"estimator: {reason}; holding the previous estimate", EstimatorWarning,
                      stacklevel=3)  # fmt: skip
        return self._hold(reason, t0)
