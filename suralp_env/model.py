"""The SURALP biped as an MJCF model, built with `dm_control.mjcf` from typed parameters.

Geometry defaults are the paper's Table II (upper leg 0.28 m, lower leg 0.27 m,
sole-to-ankle 0.124 m, foot 0.24 m x 0.15 m, 114 kg). The paper gives no mass
split; ours (trunk with arms and head 79 kg, each leg 17.5 kg = 15% of the total)
is the one a prototype of this walk used without falling.

Each sole touches the floor only through small spheres at its contact points
(Table I's four corners by default), so the simulator's per-point normal force
is the exact ground truth of what the paper estimates. A touch sensor per
point reads that force (``docs/model.md`` shows it equals ``mj_contactForce``).

Frames: world x forward, y left, z up. Every leg joint is zero with the leg
straight down and the foot flat; hip pitch, knee and ankle pitch turn about
+y (a positive knee angle bends the knee), hip and ankle roll about +x, hip
yaw about +z.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import mujoco
import numpy as np
from dm_control import mjcf

from suralp_env import constants as C
from suralp_env.params import Shape, normalise_fields

TABLE_I_CORNERS_IN_FOOT = np.array(
    [[-0.110, 0.0675], [0.122, 0.0675], [-0.110, -0.0675], [0.122, -0.0675]]
)
"""(4, 2) contact points (x, y) in the foot frame, m: the paper's Table I in our axes."""


@dataclass(frozen=True)
class LinkInertia:
    """Mass [kg], centre of mass in the link frame [m] and principal inertia [kg m^2]."""

    mass: float
    com: tuple[float, float, float]
    diaginertia: tuple[float, float, float]

    def __post_init__(self) -> None:
        normalise_fields(self, {"mass": (), "com": (3,), "diaginertia": (3,)})
        if not self.mass > 0:
            raise ValueError(f"LinkInertia.mass must be > 0 kg, got {self.mass}")


_LINKS = ("trunk", "hip_yaw_link", "hip_roll_link", "thigh", "shank", "ankle_link", "foot")


@dataclass(frozen=True)
class RobotParams:
    """Every tunable of the model. Lengths in m, masses in kg, gains in SI.

    Attributes:
        upper_leg_m: hip to knee (Table II).
        lower_leg_m: knee to ankle (Table II).
        sole_to_ankle_m: ankle axis to sole plane (Table II).
        foot_length_m, foot_width_m: sole outline, drawn only (Table II).
        hip_offset_y_m: lateral distance of each hip from the trunk origin.
        hip_offset_z_m: hips sit this far below the trunk origin.
        contact_points_in_foot: (n, 2) points where the sole touches, foot frame.
        contact_radius_m: radius of the contact spheres.
        trunk, hip_yaw_link, ...: inertia of each link (trunk includes arms, head).
        imu_pos_in_trunk: IMU site position in the trunk frame.
        kp: servo stiffness [N m/rad]; kv: servo damping [N m s/rad].
        torque_limit_nm: actuator torque limit (symmetric).
        armature: rotor inertia reflected to each joint [kg m^2].
        friction: sliding friction coefficient of the contact spheres and floor.
        contact_solref: MuJoCo solref (time constant s, damping ratio) of the spheres.
        timestep_s: simulation step (the paper samples at 1 kHz).
        joint_limits_rad: (lo, hi) per leg joint in `constants.LEG_JOINTS` order.
    """

    upper_leg_m: float = 0.28
    lower_leg_m: float = 0.27
    sole_to_ankle_m: float = 0.124
    foot_length_m: float = 0.24
    foot_width_m: float = 0.15
    hip_offset_y_m: float = 0.09
    hip_offset_z_m: float = 0.10
    contact_points_in_foot: tuple[tuple[float, float], ...] = tuple(
        map(tuple, TABLE_I_CORNERS_IN_FOOT.tolist())
    )
    contact_radius_m: float = 0.005
    trunk: LinkInertia = LinkInertia(79.0, (0.0, 0.0, 0.17), (4.2, 3.2, 1.6))
    hip_yaw_link: LinkInertia = LinkInertia(1.5, (0.0, 0.0, 0.0), (0.003, 0.003, 0.003))
    hip_roll_link: LinkInertia = LinkInertia(1.5, (0.0, 0.0, 0.0), (0.003, 0.003, 0.003))
    thigh: LinkInertia = LinkInertia(7.0, (0.0, 0.0, -0.14), (0.052, 0.052, 0.0126))
    shank: LinkInertia = LinkInertia(4.0, (0.0, 0.0, -0.135), (0.027, 0.027, 0.005))
    ankle_link: LinkInertia = LinkInertia(0.5, (0.0, 0.0, 0.0), (0.0005, 0.0005, 0.0005))
    foot: LinkInertia = LinkInertia(3.0, (0.006, 0.0, -0.09), (0.0063, 0.015, 0.02))
    imu_pos_in_trunk: tuple[float, float, float] = (0.0, 0.0, 0.10)
    kp: float = 30000.0
    kv: float = 300.0
    torque_limit_nm: float = 600.0
    armature: float = 0.3
    friction: float = 1.0
    contact_solref: tuple[float, float] = (0.005, 1.0)
    timestep_s: float = 0.001
    joint_limits_rad: tuple[tuple[float, float], ...] = (
        (-0.6, 0.6),  # hip yaw
        (-0.6, 0.6),  # hip roll
        (-1.8, 1.2),  # hip pitch
        (-0.05, 2.4),  # knee
        (-1.2, 1.2),  # ankle pitch
        (-0.6, 0.6),  # ankle roll
    )

    def __post_init__(self) -> None:
        # arrays and lists become tuples: the params are hashed and compared
        shapes: dict[str, Shape] = {
            f.name: () for f in fields(self) if f.type == "float"
        }  # fmt: skip
        shapes.update(
            contact_points_in_foot=(None, 2),
            imu_pos_in_trunk=(3,),
            contact_solref=(2,),
            joint_limits_rad=(len(C.LEG_JOINTS), 2),
        )
        normalise_fields(self, shapes)
        for name in _LINKS:
            if not isinstance(getattr(self, name), LinkInertia):
                raise TypeError(
                    f"RobotParams.{name} must be a LinkInertia, got {getattr(self, name)!r}"
                )
        for name in ("upper_leg_m", "lower_leg_m", "sole_to_ankle_m", "timestep_s", "kp"):
            if not getattr(self, name) > 0:
                raise ValueError(f"RobotParams.{name} must be positive, got {getattr(self, name)}")

    @property
    def links(self) -> tuple[LinkInertia, ...]:
        """Leg link inertias in `constants.LEG_BODIES` order."""
        return (
            self.hip_yaw_link,
            self.hip_roll_link,
            self.thigh,
            self.shank,
            self.ankle_link,
            self.foot,
        )

    @property
    def leg_mass_kg(self) -> float:
        return float(sum(link.mass for link in self.links))

    @property
    def total_mass_kg(self) -> float:
        return self.trunk.mass + 2.0 * self.leg_mass_kg

    @property
    def n_contacts_per_foot(self) -> int:
        return len(self.contact_points_in_foot)


def _inertial(body: mjcf.Element, link: LinkInertia) -> None:
    body.add("inertial", pos=link.com, mass=link.mass, diaginertia=link.diaginertia)


def _add_leg(trunk: mjcf.Element, side: str, p: RobotParams) -> None:
    sign = 1.0 if side == "left" else -1.0
    limits = dict(zip(C.LEG_JOINTS, p.joint_limits_rad, strict=True))
    axes = {
        "hip_yaw": (0, 0, 1),
        "hip_roll": (1, 0, 0),
        "hip_pitch": (0, 1, 0),
        "knee": (0, 1, 0),
        "ankle_pitch": (0, 1, 0),
        "ankle_roll": (1, 0, 0),
    }
    offsets = {
        "hip_yaw_link": (0.0, sign * p.hip_offset_y_m, -p.hip_offset_z_m),
        "hip_roll_link": (0.0, 0.0, 0.0),
        "thigh": (0.0, 0.0, 0.0),
        "shank": (0.0, 0.0, -p.upper_leg_m),
        "ankle_link": (0.0, 0.0, -p.lower_leg_m),
        "foot": (0.0, 0.0, 0.0),
    }
    parent = trunk
    for body_name, joint_name, link in zip(C.LEG_BODIES, C.LEG_JOINTS, p.links, strict=True):
        body = parent.add("body", name=f"{side}_{body_name}", pos=offsets[body_name])
        _inertial(body, link)
        body.add(
            "joint",
            name=f"{side}_{joint_name}",
            axis=axes[joint_name],
            range=limits[joint_name],
            armature=p.armature,
        )
        parent = body
        if body_name in ("thigh", "shank"):  # a capsule down to the next joint
            length, radius = {"thigh": (p.upper_leg_m, 0.05), "shank": (p.lower_leg_m, 0.04)}[
                body_name
            ]
            body.add(
                "geom",
                type="capsule",
                fromto=(0, 0, 0, 0, 0, -length),
                size=(radius,),
                material="leg",
                contype=0,
                conaffinity=0,
            )
        elif body_name == "hip_roll_link":
            body.add(
                "geom", type="sphere", size=(0.06,), material="joint", contype=0, conaffinity=0
            )
    foot = parent
    z_sole = -p.sole_to_ankle_m
    pts = np.asarray(p.contact_points_in_foot)
    x_mid = 0.5 * (pts[:, 0].min() + pts[:, 0].max())
    foot.add(
        "geom",
        type="box",
        pos=(x_mid, 0.0, z_sole + 0.02),
        size=(0.5 * p.foot_length_m, 0.5 * p.foot_width_m, 0.02),
        material="foot",
        contype=0,
        conaffinity=0,
    )
    foot.add(
        "geom",
        type="capsule",
        fromto=(0, 0, 0, 0, 0, z_sole + 0.04),
        size=(0.03,),
        material="leg",
        contype=0,
        conaffinity=0,
    )
    foot.add(
        "site", name=C.sole_site(side), pos=(0.0, 0.0, z_sole), size=(0.01,), rgba=(1, 1, 0, 1)
    )
    r = p.contact_radius_m
    for k, (x, y) in enumerate(pts, start=1):
        name = C.corner_name(side, k)
        foot.add(
            "geom",
            name=name,
            type="sphere",
            size=(r,),
            pos=(x, y, z_sole + r),
            material="corner",
            friction=(p.friction, 0.005, 0.0001),
            solref=p.contact_solref,
            condim=3,
            contype=1,
            conaffinity=0,
        )
        # The touch zone: a sphere around the contact sphere; contacts of this
        # sphere with the floor have their point inside it.
        foot.add(
            "site",
            name=name,
            type="sphere",
            size=(2.5 * r,),
            pos=(x, y, z_sole + r),
            rgba=(1, 0, 0, 0.3),
        )


def build_mjcf(params: RobotParams | None = None) -> mjcf.RootElement:
    """Build the MJCF tree of the robot on a floor.

    Args:
        params: model parameters; defaults reproduce the paper's SURALP.

    Returns:
        A `dm_control.mjcf.RootElement`; `export_xml` writes it to disk.
    """
    p = params or RobotParams()
    root = mjcf.RootElement(model="suralp")
    root.compiler.angle = "radian"
    root.option.timestep = p.timestep_s
    root.option.integrator = "Euler"
    root.option.gravity = (0.0, 0.0, -9.81)
    getattr(root.visual, "global").offwidth = 1280
    getattr(root.visual, "global").offheight = 720
    root.asset.add(
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width=512,
        height=512,
        rgb1=(0.85, 0.85, 0.85),
        rgb2=(0.7, 0.7, 0.7),
    )
    root.asset.add("material", name="grid", texture="grid", texrepeat=(8, 8), reflectance=0.05)
    root.asset.add("material", name="trunk", rgba=(0.25, 0.4, 0.7, 1))
    root.asset.add("material", name="leg", rgba=(0.6, 0.6, 0.65, 1))
    root.asset.add("material", name="joint", rgba=(0.3, 0.3, 0.35, 1))
    root.asset.add("material", name="foot", rgba=(0.2, 0.2, 0.25, 1))
    root.asset.add("material", name="corner", rgba=(0.9, 0.2, 0.1, 1))
    root.worldbody.add("light", pos=(0, 0, 4), dir=(0, 0, -1), directional=True)
    root.worldbody.add(
        "geom",
        name=C.FLOOR_GEOM,
        type="plane",
        size=(0, 0, 0.05),
        material="grid",
        friction=(p.friction, 0.005, 0.0001),
        contype=0,
        conaffinity=1,
    )

    trunk = root.worldbody.add("body", name=C.TRUNK_BODY, pos=(0, 0, 1.0))
    trunk.add("freejoint", name=C.ROOT_JOINT)
    _inertial(trunk, p.trunk)
    trunk.add(
        "geom",
        type="box",
        pos=(0, 0, 0.2),
        size=(0.12, 0.17, 0.25),
        material="trunk",
        contype=0,
        conaffinity=0,
    )
    trunk.add(
        "geom",
        type="sphere",
        pos=(0, 0, 0.58),
        size=(0.1,),
        material="trunk",
        contype=0,
        conaffinity=0,
    )
    trunk.add("site", name=C.IMU_SITE, pos=p.imu_pos_in_trunk, size=(0.02,), rgba=(0, 1, 0, 1))
    root.worldbody.add(
        "camera",
        name=C.TRACKING_CAMERA,
        mode="trackcom",
        pos=(1.0, -3.0, 1.35),
        xyaxes=(0.949, 0.316, 0, -0.059, 0.177, 0.983),
    )
    for side in C.SIDES:
        _add_leg(trunk, side, p)

    for joint in C.JOINT_NAMES:
        root.actuator.add(
            "position",
            name=joint,
            joint=joint,
            kp=p.kp,
            kv=p.kv,
            forcelimited=True,
            forcerange=(-p.torque_limit_nm, p.torque_limit_nm),
        )

    s = root.sensor
    s.add("accelerometer", name=C.ACCEL_SENSOR, site=C.IMU_SITE)
    s.add("gyro", name=C.GYRO_SENSOR, site=C.IMU_SITE)
    for joint in C.JOINT_NAMES:
        s.add("jointpos", name=C.joint_pos_sensor(joint), joint=joint)
    for joint in C.JOINT_NAMES:
        s.add("jointvel", name=C.joint_vel_sensor(joint), joint=joint)
    for joint in C.JOINT_NAMES:
        s.add("actuatorfrc", name=C.joint_effort_sensor(joint), actuator=joint)
    for side in C.SIDES:
        for k in range(1, p.n_contacts_per_foot + 1):
            s.add("touch", name=C.touch_sensor(side, k), site=C.corner_name(side, k))
    s.add("framepos", name=C.TRUNK_POS_SENSOR, objtype="body", objname=C.TRUNK_BODY)
    s.add("framequat", name=C.TRUNK_QUAT_SENSOR, objtype="body", objname=C.TRUNK_BODY)
    s.add("framelinvel", name=C.TRUNK_LINVEL_SENSOR, objtype="body", objname=C.TRUNK_BODY)
    s.add("frameangvel", name=C.TRUNK_ANGVEL_SENSOR, objtype="body", objname=C.TRUNK_BODY)
    s.add("subtreecom", name=C.COM_POS_SENSOR, body=C.TRUNK_BODY)
    s.add("subtreelinvel", name=C.COM_VEL_SENSOR, body=C.TRUNK_BODY)
    for side in C.SIDES:
        # Net ground reaction on the foot (negated, about a force-weighted point,
        # world axes): found, force (3), torque (3), point (3). See physics.py.
        s.add(
            "contact",
            name=C.foot_contact_sensor(side),
            body1=C.foot_body(side),
            data="found force torque pos",
            reduce="netforce",
        )
    for side in C.SIDES:
        s.add("framepos", name=C.sole_pos_sensor(side), objtype="site", objname=C.sole_site(side))
        s.add("framequat", name=C.sole_quat_sensor(side), objtype="site", objname=C.sole_site(side))
        for axis in "xyz":
            s.add(
                f"frame{axis}axis",
                name=C.sole_axis_sensor(side, axis),
                objtype="site",
                objname=C.sole_site(side),
            )
    return root


def build_model(params: RobotParams | None = None) -> mujoco.MjModel:
    """Compile the robot to an `MjModel` (see `build_mjcf`)."""
    root = build_mjcf(params)
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())


def export_xml(path: str, params: RobotParams | None = None) -> None:
    """Write the generated MJCF to ``path`` (view it with ``python -m mujoco.viewer``)."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(build_mjcf(params).to_xml_string())
