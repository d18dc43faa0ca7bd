"""Named access to what the robot measures and to the simulator's ground truth.

In the manner of dm_control's ``Physics``: sensor slices are resolved from names
once, and every reading comes from rows of ``MjData.sensordata`` recorded after
each `mj_step` (one row per 1 kHz substep). Those rows describe the state at
the *start* of that step, the state whose contact forces drove it; so raw
samples and truth in a row are always consistent.

Truth definitions (all world frame unless the name says otherwise):
- corner normal force: MuJoCo touch sensor at each contact sphere, equal to the
  normal component of `mj_contactForce` (checked in the tests);
- foot wrench: the net contact wrench on the foot (a MuJoCo ``contact`` sensor
  with ``reduce="netforce"``, which reports the reaction on the ground about a
  force-weighted point): force in world axes, moment about the foot-frame
  origin in foot axes;
- CoP in the foot frame: (-M_y / F_z, M_x / F_z) of that wrench, foot axes;
- CoM acceleration: Newton's law over the whole robot,
  c_ddot = (sum of foot forces + applied push) / m + g (exact for the free-base
  model; the tests check it against the CoM trajectory differentiated).
"""

from __future__ import annotations

import mujoco
import numpy as np

from suralp_env import constants as C
from suralp_env.foot_wrench import foot_wrench

MIN_NORMAL_FORCE_N = 1.0
"""A foot carrying less than this normal force counts as not in contact (truth)."""


class SuralpPhysics:
    """Sensor slices of a SURALP model and conversions of recorded rows.

    Args:
        model: a model built by `suralp_env.model.build_model`.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.n_corners = sum(
            1 for i in range(model.nsensor) if model.sensor(i).name.endswith("_touch")
        )
        self.corners_per_foot = self.n_corners // 2

        def cols(name: str) -> slice:
            sid = model.sensor(name).id
            adr, dim = model.sensor_adr[sid], model.sensor_dim[sid]
            return slice(adr, adr + dim)

        def span(names: list[str]) -> slice:
            """One slice over sensors that sit next to each other in sensordata."""
            parts = [cols(nm) for nm in names]
            for p0, p1 in zip(parts, parts[1:], strict=False):
                if p0.stop != p1.start:
                    raise ValueError(f"sensors {names} are not contiguous in sensordata")
            return slice(parts[0].start, parts[-1].stop)

        self.accel = cols(C.ACCEL_SENSOR)
        self.gyro = cols(C.GYRO_SENSOR)
        self.joint_pos = span([C.joint_pos_sensor(j) for j in C.JOINT_NAMES])
        self.joint_vel = span([C.joint_vel_sensor(j) for j in C.JOINT_NAMES])
        self.joint_effort = span([C.joint_effort_sensor(j) for j in C.JOINT_NAMES])
        self.touch = span(
            [C.touch_sensor(s, k) for s in C.SIDES for k in range(1, self.corners_per_foot + 1)]
        )
        self.trunk_pos = cols(C.TRUNK_POS_SENSOR)
        self.trunk_quat = cols(C.TRUNK_QUAT_SENSOR)
        self.trunk_linvel = cols(C.TRUNK_LINVEL_SENSOR)
        self.trunk_angvel = cols(C.TRUNK_ANGVEL_SENSOR)
        self.com_pos = cols(C.COM_POS_SENSOR)
        self.com_vel = cols(C.COM_VEL_SENSOR)
        self.foot_contact = span([C.foot_contact_sensor(s) for s in C.SIDES])  # 2 x 10
        self.foot_frames = span(  # per foot: pos 3, quat 4, x/y/z axes 9
            [
                nm
                for s in C.SIDES
                for nm in (C.sole_pos_sensor(s), C.sole_quat_sensor(s))
                + tuple(C.sole_axis_sensor(s, a) for a in "xyz")
            ]
        )
        self.trunk_body = model.body(C.TRUNK_BODY).id
        self.corner_geoms = np.array(
            [
                model.geom(C.corner_name(s, k)).id
                for s in C.SIDES
                for k in range(1, self.corners_per_foot + 1)
            ]
        )
        self.floor_geom = model.geom(C.FLOOR_GEOM).id
        self.total_mass = float(model.body_subtreemass[self.trunk_body])
        self._nominal_trunk_mass = float(model.body_mass[self.trunk_body])
        self.gravity = np.array(model.opt.gravity)

    def set_friction(self, model: mujoco.MjModel, mu: float) -> None:
        """Set the sliding friction of every foot contact to ``mu`` (-).

        MuJoCo gives a contact the larger of its two geoms' friction (geoms of equal
        priority), so the floor and the contact spheres are set together; the
        torsional and rolling coefficients are left as built.
        """
        if not (np.isfinite(mu) and mu > 0):
            raise ValueError(f"friction must be finite and > 0, got {mu}")
        model.geom_friction[self.corner_geoms, 0] = mu
        model.geom_friction[self.floor_geom, 0] = mu

    @property
    def payload_kg(self) -> float:
        """Extra trunk mass set by `randomise` [kg] (0: the model as built)."""
        return float(self.model.body_mass[self.trunk_body] - self._nominal_trunk_mass)

    def randomise(
        self,
        data: mujoco.MjData,
        rng: np.random.Generator,
        friction_range: tuple[float, float] | None,
        payload_mass_range_kg: tuple[float, float] | None,
    ) -> None:
        """Draw an episode's friction U(friction_range) and extra trunk mass
        U(payload_mass_range_kg) [kg] from ``rng``, in that order (None: left as is)."""
        if friction_range is not None:
            self.set_friction(self.model, rng.uniform(*friction_range))
        if payload_mass_range_kg is not None:
            extra = rng.uniform(*payload_mass_range_kg)
            self.model.body_mass[self.trunk_body] = self._nominal_trunk_mass + extra
            mujoco.mj_setConst(self.model, data)

    def raw_samples(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """The raw signals a real robot has, from recorded rows (n, nsensordata).

        Returns:
            accelerometer (n, 3) m/s^2 and gyro (n, 3) rad/s in the IMU site frame;
            joint_pos (n, 12) rad, joint_vel (n, 12) rad/s, joint_effort (n, 12) N m
            (the actuator torque, before any sensor model), in `JOINT_NAMES` order.
        """
        return {
            "accelerometer": rows[:, self.accel],
            "gyro": rows[:, self.gyro],
            "joint_pos": rows[:, self.joint_pos],
            "joint_vel": rows[:, self.joint_vel],
            "joint_effort": rows[:, self.joint_effort],
        }

    def truth(self, rows: np.ndarray, push_force: np.ndarray) -> dict[str, np.ndarray]:
        """Ground truth from recorded rows (n, nsensordata) and pushes (n, 3) N.

        Returns a dict of arrays with a leading axis of n samples; see the module
        docstring for definitions and `docs/env.md` for every key. The wrench keys
        come from the compiled `foot_wrench`; the others are views of ``rows``.
        """
        n = rows.shape[0]
        frames = rows[:, self.foot_frames].reshape(n, 2, 16)
        force, moment_foot, cop, loaded, com_acc = foot_wrench(
            rows, self.foot_contact, self.foot_frames, push_force, self.total_mass,
            self.gravity, MIN_NORMAL_FORCE_N,
        )  # fmt: skip
        return {
            "corner_forces": rows[:, self.touch],
            "foot_force_in_world": force,
            "foot_moment_in_foot": moment_foot,
            "cop_in_foot": cop,
            "contact": loaded,
            "com_pos": rows[:, self.com_pos],
            "com_vel": rows[:, self.com_vel],
            "com_acc": com_acc,
            "base_pos": rows[:, self.trunk_pos],
            "base_quat": rows[:, self.trunk_quat],
            "base_linvel": rows[:, self.trunk_linvel],
            "base_angvel": rows[:, self.trunk_angvel],
            "foot_pos": frames[..., 0:3],
            "foot_quat": frames[..., 3:7],
            "push_force": push_force,
        }


def tilt_from_quat(quat: np.ndarray) -> np.ndarray:
    """Angle (...,) rad between a body's z axis and the world's, from quats (..., 4) wxyz."""
    if np.ndim(quat) == 1:  # one quaternion: scalar arithmetic, the same values, 3x faster
        _, q1, q2, _ = quat.tolist() if isinstance(quat, np.ndarray) else quat
        cos_tilt = 1 - 2 * (q1 * q1 + q2 * q2)
        return np.arccos(min(max(cos_tilt, -1.0), 1.0))
    cos_tilt = 1 - 2 * (quat[..., 1] ** 2 + quat[..., 2] ** 2)
    # np.clip's values without its Python-level overhead
    return np.arccos(np.minimum(np.maximum(cos_tilt, -1.0), 1.0))
