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
from .errors import ConfigError, EstimatorWarning, ShapeError
from .geometry import hull_halfplanes, project_into_hull
from .kalman import CornerKalman
from .orientation import MahonyFilter
from .qp import SIDE, CornerForceQP, FootWrenchQP
from .robot import MujocoKinematics, RobotDescription
from .sample import Estimate, InputLimits, Sample, high_foot_note, unloaded_note
from .solvers import make_solver
from .views import RebindsViews


class ContactForceEstimator(RebindsViews):
    """Estimates contact wrenches and corner normal forces from IMU + encoder samples.

    Args:
        robot: the :class:`RobotDescription` (mass, contact points, friction, gravity,
            kinematics).
        config: an :class:`EstimatorConfig`, e.g. ``EstimatorConfig.preset("paper")``
            (the default).

    Use :meth:`update` once per sample (in time order) and :meth:`reset` between runs.
    Bad shapes raise :class:`~estimator.errors.ShapeError`. A sample holding NaN or inf
    in any field, or a value beyond the config's `InputLimits`, or missing a field the
    config needs (``joint_effort``, a known ``orientation``), returns the previous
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
        pts = robot.contact_points
        self.n_corners = n = robot.n_corners
        box = None
        if cfg.symmetric_cop_box:
            ext = pts.max(axis=(0, 1)) - pts.min(axis=(0, 1))
            box = tuple(cfg.cop_box_size_m) if cfg.cop_box_size_m else (ext[0], ext[1])
        rows = foot_constraints(pts[0], robot.friction, cfg.qp1_constraints, box)
        if not np.array_equal(pts[0], pts[1]):  # feet that differ: one row set per foot
            rows = (rows, foot_constraints(pts[1], robot.friction, cfg.qp1_constraints, box))
        self.qp1 = FootWrenchQP(
            rows, cfg.qp1_weight, literal_cost=cfg.literal_cost,
            swing_as_equalities=cfg.swing_as_equalities,
        )  # fmt: skip
        self.qp2 = CornerForceQP(pts, cfg.qp2_mode, cfg.qp2_weight)
        self._hulls = []
        for i in (0, 1):
            normals, offsets = hull_halfplanes(pts[i])
            self._hulls.append((normals, offsets, _hull_vertices(normals, offsets)))
        self._hull_rows = [
            [(float(a), float(b), float(o)) for (a, b), o in zip(h[0], h[1], strict=True)]
            for h in self._hulls
        ]
        self.solver = make_solver(cfg.solver)
        self.orientation = MahonyFilter(
            cfg.mahony_kp, cfg.mahony_ki, float(np.linalg.norm(robot.gravity)),
            cfg.mahony_accel_gate,
        )  # fmt: skip
        self.kalman = CornerKalman(2 * n, cfg.kalman_q, cfg.kalman_r, cfg.kalman_p0)
        self.dynamics: InverseDynamicsWrench | None = None
        self.effort_rows: EffortRows | None = None
        needs_id = cfg.dynamics != "com" or cfg.contact_source == "estimated"
        if needs_id and isinstance(robot.kinematics, MujocoKinematics):
            self.dynamics = InverseDynamicsWrench(
                robot.kinematics, cfg.joint_acc_cutoff_hz, cfg.angular_acc_cutoff_hz
            )
            self.effort_rows = EffortRows(
                self.dynamics, *scaling.effort_row_sigmas(robot, cfg),
                scaling.external_force_sigma(robot.weight_n, cfg.external_force_sigma_n),
            )  # fmt: skip
        elif cfg.dynamics != "com":
            raise ConfigError(f"dynamics={cfg.dynamics!r} needs MujocoKinematics")
        self.contact_estimator = ContactEstimator(
            pts,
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
        from .compiled import make_core  # imports numba: only when an estimator is built

        self.core = make_core(self)  # the compiled core, or None (core_unsupported: why)
        self.reset()

    _VIEWS = ("_force3",)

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
        self.last = Estimate.zeros(self.n_corners)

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
        """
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

        Args:
            sample: a :class:`Sample` with ``joint_pos`` of shape (n_joints,).

        Returns:
            an :class:`Estimate` (shapes, frames, units documented there).

        Raises:
            ShapeError: the sample's joint arrays do not match the robot's joint count.
        """
        t0 = time.perf_counter()
        nj = self.n_joints
        if sample.joint_pos.shape != (nj,):
            raise ShapeError("joint_pos", (nj,), sample.joint_pos.shape)
        if self.core is not None:  # the same checks and stages, compiled
            est = self.core.update(sample)
            if est.found:
                self.last = est
            return est
        bad = sample.problem(self._limits)
        if bad is not None:
            return self._hold(bad, t0)
        cfg = self.config
        efforts = sample.joint_effort
        if cfg.dynamics == "effort-aware" and efforts is None:
            return self._hold("dynamics='effort-aware' needs joint_effort in the sample", t0)
        quat = self._orientation(sample)  # the first call that moves a filter state
        if quat is None:
            return self._hold("no orientation in sample (orientation_source='known')", t0)
        kin = self.robot.kinematics.forward(quat, sample.joint_pos)
        target = self._target
        if self.dynamics is not None:
            mujoco.mju_quat2Mat(self._rot9, quat)
            id_target = self.dynamics.target(
                quat, self._rot9.reshape(3, 3), sample.gyro, sample.accelerometer,
                sample.joint_pos, sample.joint_vel, sample.dt_s, self.robot.gravity,
            )  # fmt: skip
        if cfg.dynamics == "com":  # m (c_ddot - g) = m R a_imu, H_dot = 0
            mujoco.mju_rotVecQuat(self._force3, sample.accelerometer, quat)
            self._force3 *= self.robot.mass
            target[3:] = 0.0
        else:
            target[:] = id_target
        rows = None
        if self.effort_rows is not None and efforts is not None:
            rows = self.effort_rows.build(efforts)
        c = sample.contact
        heights = self.contact_estimator.lowest_point_heights(kin.feet_pos_rel_com, kin.feet_rot)
        if cfg.contact_source == "estimated":
            leg_fz = self.effort_rows.leg_wrenches()[:, 2] if rows is not None else None
            ground = math.sqrt(float(target[:3] @ target[:3]))
            loaded = self.last.force_in_foot[:, 2] if cfg.dynamics == "effort-aware" else None
            c = self.contact_estimator.update(
                leg_fz, heights, c, ground_force_n=ground, loaded_fz=loaded
            )
        contact, notes = self._check_flags(c, heights)
        n = self.n_corners
        wrench_f = np.zeros((2, 6))  # foot-frame [F, M] per foot
        cop = np.zeros(4)
        corners = np.zeros(2 * n)
        active: list[str] = []
        violated: list[str] = []
        solve_us = 0.0
        reason = "; ".join(notes) if notes else "ok"
        if not (contact[0] or contact[1]):
            reason = "flight"
        else:
            if cfg.dynamics == "effort-aware":
                prob, feet = self.qp1.build_from_rows(contact, *rows)
            else:
                share = (
                    _com_share_left(kin.feet_pos_rel_com)
                    if cfg.ds_com_share_weight > 0 and contact == (True, True)
                    else None
                )
                prob, feet = self.qp1.build(
                    contact, kin.feet_pos_rel_com, kin.feet_rot, target, share,
                    cfg.ds_com_share_weight,
                )  # fmt: skip
            if cfg.method == "pinv":
                x = self.qp1.unconstrained(prob)
            else:
                res = self.solver.solve(prob)
                solve_us += res.solve_time_us
                if not res.found:
                    return self._fail(f"QP 1 failed: {res.status}", t0)
                x = res.x
                _add_active(active, res, prob)
            loaded: list[int] = []
            xs = x.tolist()
            for k, i in enumerate(feet):
                if not contact[i]:
                    continue
                w = xs[6 * k : 6 * k + 6]
                wrench_f[i] = w
                fz = w[2]
                if cfg.method == "pinv":
                    violated += self._violations(i, wrench_f[i])
                if abs(fz) <= cfg.min_force_n:
                    notes.append(unloaded_note(i))
                    reason = "; ".join(notes)
                    continue
                if cfg.paper_cop_sign:
                    cop[2 * i], cop[2 * i + 1] = w[4] / fz, -w[3] / fz
                else:
                    cop[2 * i], cop[2 * i + 1] = -w[4] / fz, w[3] / fz
                loaded.append(i)
            if not loaded:  # every flagged foot unloaded: nothing pushes on the robot
                reason = "flight"
                wrench_f[:] = 0.0
                contact = (False, False)
            elif cfg.method == "pinv":
                for i in loaded:
                    f = self.qp2.pseudo_inverse(i, float(wrench_f[i, 2]), cop[2 * i : 2 * i + 2])
                    corners[n * i : n * i + n] = f
                    violated += [
                        f"{SIDE[i]}.corner{j + 1}>=0"
                        for j in np.flatnonzero(f < -cfg.violation_tol)
                    ]
            elif loaded:
                feet2 = tuple(loaded)
                cop2 = self._project(cop, loaded) if cfg.project_cop_into_hull else cop
                prob2 = self.qp2.build(feet2, wrench_f[:, 2], cop2)
                f = self.qp2.equality_solution(feet2) if cfg.qp2_fast_path else None
                if f is None or min(f.tolist()) < 0.0:  # bounds matter: solve the QP
                    res2 = self.solver.solve(prob2)
                    solve_us += res2.solve_time_us
                    if not res2.found:
                        return self._fail(f"QP 2 failed: {res2.status}", t0)
                    f = res2.x
                    _add_active(active, res2, prob2)
                if len(loaded) == 2:
                    corners[:] = f
                else:
                    i = loaded[0]
                    corners[n * i : n * i + n] = f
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

    # ----------------------------------------------------------------- helpers
    def _check_flags(
        self, flags: np.ndarray, heights: np.ndarray
    ) -> tuple[tuple[bool, bool], list[str]]:
        """Contact flags (2,) against the kinematics: a flagged foot whose lowest point
        is more than ``max_flag_height_m`` above the other foot's (``heights`` (2,) m)
        is unloaded. Returns the flags used and a note per foot unflagged."""
        out = [bool(flags[0]), bool(flags[1])]
        notes: list[str] = []
        hmax = self.max_flag_height_m
        for i in (0, 1):
            if out[i] and heights[i] > hmax:
                out[i] = False
                notes.append(high_foot_note(i, float(heights[i]), hmax))
        return (out[0], out[1]), notes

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

    def _violations(self, i: int, w: np.ndarray) -> list[str]:
        """QP 1 rows the foot-frame wrench ``w`` (6,) violates (pinv baseline only)."""
        tol = self.config.violation_tol
        rows = self.qp1.foot_rows[i]
        g = rows.matrix @ w
        out = [f"{SIDE[i]}.{rows.names[j]}" for j in np.flatnonzero(g > tol)]
        normals, offsets, _ = self._hulls[i]
        fz = float(w[2])
        if fz > tol:
            p = np.array([-w[4] / fz, w[3] / fz])
            if np.any(normals @ p > offsets + tol):
                out.append(f"{SIDE[i]}.cop_in_hull")
        return out

    def _project(self, cop: np.ndarray, feet: list[int]) -> np.ndarray:
        """``cop`` (4,) with each listed foot's CoP moved into its contact hull."""
        out = cop
        for i in feet:
            x, y = float(cop[2 * i]), float(cop[2 * i + 1])
            if all(a * x + b * y <= o for a, b, o in self._hull_rows[i]):
                continue
            if out is cop:
                out = cop.copy()
            out[2 * i : 2 * i + 2] = project_into_hull(cop[2 * i : 2 * i + 2], *self._hulls[i])
        return out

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


def _add_active(active: list[str], res, prob) -> None:
    """Append the names of the rows active at the solution ``res`` of ``prob``."""
    idx = res.active.nonzero()[0]
    if idx.size:
        active += [prob.names[j] for j in idx.tolist()]


def _com_share_left(feet_pos_rel_com: np.ndarray) -> float:
    """Share of the load on the left foot implied by where the CoM's ground projection
    lies on the segment from the right foot origin (0) to the left one (1)."""
    r = feet_pos_rel_com[0, :2]
    d = feet_pos_rel_com[1, :2] - r
    den = float(d @ d)
    return 0.5 if den < 1e-12 else min(max(float(-r @ d) / den, 0.0), 1.0)


def _hull_vertices(normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Vertices (k,2) of the polygon ``normals @ p <= offsets`` (edges in order)."""
    k = len(offsets)
    v = np.empty((k, 2))
    for j in range(k):
        a = np.array([normals[j - 1], normals[j]])
        v[j] = np.linalg.solve(a, [offsets[j - 1], offsets[j]])
    return v
