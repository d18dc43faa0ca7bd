"""Defaults that scale with the robot.

The estimator's noise and threshold defaults were tuned on a 114 kg biped with
0.232 m long feet and 600 N*m joint actuators (the SURALP model): they are kept as
those values scaled by the robot's own weight m |g|, foot length and actuator limits,
so a 30 kg humanoid gets thresholds a quarter as large instead of SURALP's newtons.
The reference robot gets exactly the tuned numbers back.

- Contact force thresholds (``ContactThresholds``): 60 / 30 N (planned down) and
  80 / 40 N (planned swing) at 1118.34 N, i.e. 5.37 / 2.68 / 7.15 / 3.58% of m g, and
  the 15 N QP-1 "off" threshold (1.34%);
  height thresholds 20, 10 and 3 mm at a 0.232 m foot, i.e. 8.6%, 4.3% and 1.3% of its
  length (``max_height_m``, ``on_max_height_m``, ``touch_height_m``).
- Effort-row noise: 1/300 of the joint's actuator force limit (2 N*m for 600 N*m;
  ``forcerange``, the joint's ``actuatorfrcrange``, or a motor's ``ctrlrange * gear``),
  else 2 N*m scaled by the weight; or given (one value, or one per joint).
- Free-joint row noise: 5 N and 2 N*m at 1118.34 N (0.45% of m g, 0.18% of m g x 1 m).
- Prior of an unknown push force (``external_force_sigma_n`` None): 10 N at 1118.34 N.
- Low-pass cut-offs of the differentiated encoder velocities and gyro
  (``joint_acc_cutoff_hz`` / ``angular_acc_cutoff_hz`` None): 40 Hz on SURALP's legs
  (hip to sole 0.674 m, `leg_length_m`), scaled by dynamic similarity: a robot whose
  legs are L long moves on time scales ``sqrt(L / g)``, so the frequencies of its
  motions, and the cut-off that passes them with the same lag, scale as
  ``f_c = 40 Hz * sqrt(0.674 m / L)`` (a 0.4 m leg: 52 Hz).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .contact import ContactThresholds
from .errors import ConfigError

REFERENCE_WEIGHT_N = 114.0 * 9.81
"""m |g| of the robot the defaults were tuned on [N]."""
REFERENCE_FOOT_LENGTH_M = 0.122 - -0.110
"""Its foot length (x extent of the contact points) [m]."""
EFFORT_SIGMA_PER_LIMIT = 1.0 / 300.0
"""Effort-row noise as a fraction of the joint's actuator force limit."""
_REF_EFFORT_SIGMA_NM = 2.0
_REF_BASE_FORCE_SIGMA_N = 5.0
_REF_BASE_MOMENT_SIGMA_NM = 2.0
_REF_EXTERNAL_FORCE_SIGMA_N = 10.0
REFERENCE_CUTOFF_HZ = 40.0
"""Differentiation low-pass cut-off tuned on the reference robot [Hz]."""
REFERENCE_LEG_LENGTH_M = 0.674
"""Its legs' hip-to-sole length at the reference pose (`leg_length_m`) [m]."""


def contact_thresholds(weight_n: float, foot_length_m: float) -> ContactThresholds:
    """`ContactThresholds` scaled to a robot of weight ``weight_n`` [N] whose feet are
    ``foot_length_m`` [m] long."""
    if not (weight_n > 0 and foot_length_m > 0):
        raise ConfigError(f"need weight > 0 N and foot length > 0 m, got {weight_n}, "
                          f"{foot_length_m}")  # fmt: skip
    ref = ContactThresholds()
    f, h = weight_n / REFERENCE_WEIGHT_N, foot_length_m / REFERENCE_FOOT_LENGTH_M
    return ContactThresholds(
        on_planned_n=ref.on_planned_n * f, off_planned_n=ref.off_planned_n * f,
        on_unplanned_n=ref.on_unplanned_n * f, off_unplanned_n=ref.off_unplanned_n * f,
        max_height_m=ref.max_height_m * h, touch_height_m=ref.touch_height_m * h,
        off_qp_n=ref.off_qp_n * f, on_max_height_m=ref.on_max_height_m * h,
    )  # fmt: skip


def external_force_sigma(weight_n: float, value: float | None) -> float:
    """Prior std [N] of the external (push) force of the effort-aware rows: ``value``,
    or for None 10 N scaled by the weight (0.89% of m g)."""
    if value is not None:
        return float(value)
    return _REF_EXTERNAL_FORCE_SIGMA_N * weight_n / REFERENCE_WEIGHT_N


def base_sigmas(weight_n: float) -> tuple[float, float]:
    """Default noise of the free-joint force [N] and moment [N*m] rows."""
    f = weight_n / REFERENCE_WEIGHT_N
    return _REF_BASE_FORCE_SIGMA_N * f, _REF_BASE_MOMENT_SIGMA_NM * f


def actuator_limits(model: mujoco.MjModel, joint_ids: np.ndarray) -> np.ndarray:
    """(n,) largest |effort| [N*m or N] the model's actuators can apply to each joint
    (summed over the joint's actuators); NaN where the model sets no limit."""
    out = np.full(len(joint_ids), np.nan)
    for k, j in enumerate(np.asarray(joint_ids).tolist()):
        if model.jnt_actfrclimited[j]:
            out[k] = float(np.abs(model.jnt_actfrcrange[j]).max())
            continue
        total, limited = 0.0, False
        for a in range(model.nu):
            if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
                continue
            if int(model.actuator_trnid[a, 0]) != j:
                continue
            gear = abs(float(model.actuator_gear[a, 0]))
            if model.actuator_forcelimited[a]:
                total += float(np.abs(model.actuator_forcerange[a]).max()) * gear
                limited = True
            elif model.actuator_ctrllimited[a] and _is_motor(model, a):
                total += float(np.abs(model.actuator_ctrlrange[a]).max()) * gear
                limited = True
        if limited:
            out[k] = total
    return out


def _is_motor(model: mujoco.MjModel, a: int) -> bool:
    """A direct force actuator (gain fixed, no bias): its control is a force."""
    return (int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE))  # fmt: skip


def effort_sigmas(
    model: mujoco.MjModel, joint_ids: np.ndarray, weight_n: float, given=None
) -> np.ndarray:
    """(n,) effort-row noise per estimated joint [N*m]: ``given`` (a value or (n,)) if
    not None, else from the actuator limits, else the reference scaled by the weight."""
    n = len(joint_ids)
    if given is not None:
        sig = np.asarray(given, dtype=float)
        if sig.ndim == 0:
            sig = np.full(n, float(sig))
        if sig.shape != (n,):
            raise ConfigError(f"effort_sigma_nm: expected one value or {n}, got {sig.shape}")
        if not (sig > 0).all():
            raise ConfigError(f"effort_sigma_nm must be > 0, got {sig.tolist()}")
        return sig
    lim = actuator_limits(model, joint_ids)
    fallback = _REF_EFFORT_SIGMA_NM * weight_n / REFERENCE_WEIGHT_N
    sig = np.where(np.isnan(lim) | (lim <= 0), fallback, lim * EFFORT_SIGMA_PER_LIMIT)
    return sig


def effort_row_sigmas(robot, cfg) -> tuple[float, float, np.ndarray]:
    """(base force [N], base moment [N*m], per-joint effort (n,) [N*m]) row noise of
    ``cfg`` for ``robot`` (a `RobotDescription` with `MujocoKinematics`), defaults scaled."""
    kin = robot.kinematics
    force, moment = base_sigmas(robot.weight_n)
    if cfg.base_force_sigma_n is not None:
        force = float(cfg.base_force_sigma_n)
    if cfg.base_moment_sigma_nm is not None:
        moment = float(cfg.base_moment_sigma_nm)
    sig = effort_sigmas(kin.model, kin.joint_ids, robot.weight_n, cfg.effort_sigma_nm)
    return force, moment, sig


def leg_length_m(kin) -> float:
    """Mean hip-to-sole length [m] of the two legs of ``kin`` (`MujocoKinematics`) at its
    reference pose (base at the origin, joints at their reference values): from the
    anchor of each leg's first own joint to its foot-frame origin."""
    from .effort import leg_chains_of  # local: effort imports dynamics imports robot

    m = kin.model
    d = mujoco.MjData(m)
    d.qpos[:] = kin.qpos_ref
    mujoco.mj_kinematics(m, d)
    pos, rot = np.zeros((2, 3)), np.zeros((2, 3, 3))
    kin.foot_frames(d, pos, rot)
    chains = leg_chains_of(kin)
    out = []
    for i in (0, 1):
        own = chains.own[i]
        if not len(own):
            raise ConfigError(f"leg {i} has no joint of its own: no leg length")
        hip = int(m.dof_jntid[int(own[0])])
        out.append(float(np.linalg.norm(pos[i] - d.xanchor[hip])))
    return round(float(np.mean(out)), 6)  # (to the micrometre: the reference gets 40 Hz exactly)


def differentiation_cutoff_hz(robot, value: float | None) -> float:
    """Low-pass cut-off [Hz] of a differentiated signal: ``value``, or for None the
    reference 40 Hz scaled by ``sqrt(REFERENCE_LEG_LENGTH_M / L)`` for legs L long."""
    if value is not None:
        return float(value)
    ratio = REFERENCE_LEG_LENGTH_M / leg_length_m(robot.kinematics)
    return REFERENCE_CUTOFF_HZ * float(np.sqrt(ratio))
