"""Three synthetic bipeds unlike SURALP, built with ``dm_control.mjcf``, and their scenario.

- ``light-5dof``: 14 kg, 5-joint legs (no hip yaw), short legs and small feet, an
  unnamed free joint, a rotated off-centre IMU on the pelvis.
- ``waist-imu-torso``: 38 kg, a waist yaw joint between the floating pelvis and a
  heavy torso carrying the IMU (rotated, offset), a head, arms held by servos at
  0.3 rad (not ``qpos0``: given to the estimator as fixed joints), 6-joint legs.
- ``different-feet``: 24 kg, 6-joint legs in another order (hip roll before yaw), a
  rectangular right foot and a trapezoidal, longer left foot, foot frames given as
  body + offset (no sole sites).
- ``shared-waist``: 30 kg, the floating base and the IMU on the torso, a waist yaw
  joint below it from which both legs hang: a DoF on both feet's chains.
- ``uneven-feet``: 18 kg, a right foot with four contact points and a longer left foot
  with six (a hexagon), foot frames as sole sites.

Each foot touches the floor only through corner spheres (four per foot, six on
``uneven-feet``'s left) whose lowest points lie on the sole plane of the foot frame,
so ``mj_contactForce`` gives per-corner truth. Corner vectors and arrays hold the right
foot's corners, then the left's.
`simulate` runs the scenario at 1 kHz: standing, a lateral sway (with a waist twist
where there is a waist), a weight shift onto the left foot, the right foot lifted and
put back, standing again; position servos track the joint targets.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control import mjcf

from estimator import FootFrame

SPHERE_R = 0.008
SIDES = ("right", "left")
_AXES = {"hip_yaw": "0 0 1", "hip_roll": "1 0 0", "hip_pitch": "0 1 0", "knee": "0 1 0",
         "ankle_pitch": "0 1 0", "ankle_roll": "1 0 0"}  # fmt: skip
_PITCH = {"hip_pitch": -1.0, "knee": 2.0, "ankle_pitch": -1.0}  # a flat-foot crouch / lift
_ROLL = {"hip_roll": 1.0, "ankle_roll": -1.0}  # a flat-foot lateral shift
_T_SWAY, _T_SHIFT, _T_LIFT, _T_DOWN, _T_BACK = 0.4, 2.4, 3.5, 4.5, 4.2
DURATION_S = 6.0


@dataclass
class Biped:
    """A synthetic biped: its model and what the estimator is told about it."""

    name: str
    model: mujoco.MjModel
    joint_names: tuple[str, ...]  # estimated joints, the log's column order
    leg_joints: dict[str, tuple[str, ...]]  # side -> joint names, hip to ankle
    imu_site: str
    foot_frames: tuple  # (right, left): site names or FootFrame
    corners: tuple[np.ndarray, np.ndarray]  # (n_right, 2), (n_left, 2) m, foot frames
    fixed_joints: dict[str, float] = field(default_factory=dict)
    waist: str | None = None
    crouch: float = 0.25  # rad of hip pitch in the standing pose


def _leg(parent, side, y, joints, thigh, shank, ankle_h, corners, masses, sole_site):
    hip = parent.add("body", name=f"{side}_hip", pos=[0, y, -0.06])
    body, order = hip, list(joints)
    lengths = {"hip_pitch": thigh, "knee": shank}
    for j in order:
        body.add("joint", name=f"{side}_{j}", axis=_AXES[j])
        if j in ("hip_pitch", "knee"):
            body.add("geom", type="capsule", fromto=[0, 0, 0, 0, 0, -lengths[j]], size=[0.03],
                     mass=masses[j])  # fmt: skip
            child = body.add("body", name=f"{side}_{'shank' if j == 'hip_pitch' else 'ankle'}",
                             pos=[0, 0, -lengths[j]])  # fmt: skip
        elif j == order[-1]:
            child = None
        else:
            body.add("geom", type="sphere", size=[0.025], mass=masses.get(j, 0.5))
            child = body.add("body", name=f"{side}_{j}_link")
        if child is None:
            break
        body = child
    foot = body  # the last joint's body is the foot
    foot.add("geom", type="box", size=[0.05, 0.03, 0.015], pos=[0.0, 0, -ankle_h / 2],
             mass=masses["foot"], contype=0, conaffinity=0)  # fmt: skip
    for k, (cx, cy) in enumerate(corners):
        foot.add("geom", name=f"{side}_corner{k + 1}", type="sphere", size=[SPHERE_R],
                 pos=[cx, cy, -ankle_h + SPHERE_R], mass=0.005, contype=1,
                 conaffinity=1)  # fmt: skip
    if sole_site:
        foot.add("site", name=f"{side}_sole", pos=[0, 0, -ankle_h], size=[0.01])
    return foot


def _root(name, mass):
    root = mjcf.RootElement(model=name)
    root.option.timestep = 0.001
    root.option.integrator = "Euler"
    root.default.joint.damping = 0.2
    root.default.joint.armature = 0.004 * mass  # kv dt / armature = 1: explicit damping stable
    # joint damping integrated explicitly, as the estimator's inverse dynamics models it
    # (Euler's default implicit damping makes qvel differences differ from qacc)
    root.option.flag.eulerdamp = "disable"
    root.default.geom.friction = [1.0, 0.005, 0.0001]
    root.default.geom.contype = 0
    root.default.geom.conaffinity = 0
    root.worldbody.add("geom", name="floor", type="plane", size=[5, 5, 0.1], contype=1,
                       conaffinity=1)  # fmt: skip
    return root


def _finish(root, names, mass, imu_site) -> mujoco.MjModel:
    for j in names:
        root.actuator.add("position", name=j, joint=j, kp=200.0 * mass, kv=4.0 * mass,
                          forcerange=[-8.0 * mass, 8.0 * mass], forcelimited=True)  # fmt: skip
    root.sensor.add("accelerometer", name="accelerometer", site=imu_site)
    root.sensor.add("gyro", name="gyro", site=imu_site)
    root.sensor.add("framequat", name="imu_quat", objtype="site", objname=imu_site)
    # dm_control names unnamed elements "//unnamed_..."; drop the free joint's name again
    xml = root.to_xml_string().replace(' name="//unnamed_joint_0"', "")
    return mujoco.MjModel.from_xml_string(xml, root.get_assets())


def light_biped() -> Biped:
    """14 kg, 5-joint legs, an unnamed free joint, the IMU on the pelvis."""
    joints = ("hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
    corners = np.array([[-0.05, 0.035], [0.07, 0.035], [-0.05, -0.035], [0.07, -0.035]])
    root = _root("light_5dof", 14.0)
    pelvis = root.worldbody.add("body", name="pelvis", pos=[0, 0, 0.5])
    pelvis.add("freejoint")  # unnamed, as in many published models
    pelvis.add("geom", type="box", size=[0.06, 0.09, 0.08], pos=[0.0, 0, 0.08], mass=8.0)
    pelvis.add("site", name="imu", pos=[0.02, -0.01, 0.05], quat=[0.9659258, 0, 0.258819, 0],
               size=[0.01])  # fmt: skip
    masses = {"hip_pitch": 0.9, "knee": 0.6, "foot": 0.4, "hip_roll": 0.3, "ankle_pitch": 0.2}
    for side, y in (("right", -0.06), ("left", 0.06)):
        _leg(pelvis, side, y, joints, 0.18, 0.18, 0.04, corners, masses, True)
    names = tuple(f"{s}_{j}" for s in SIDES for j in joints)
    model = _finish(root, names, 14.0, "imu")
    return Biped("light-5dof", model, names, {s: tuple(f"{s}_{j}" for j in joints) for s in SIDES},
                 "imu", ("right_sole", "left_sole"), (corners, corners))  # fmt: skip


def waist_biped() -> Biped:
    """38 kg, a waist yaw joint, the IMU on the torso above it, arms fixed at 0.3 rad."""
    joints = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
    corners = np.array([[-0.07, 0.05], [0.10, 0.05], [-0.07, -0.05], [0.10, -0.05]])
    root = _root("waist_imu_torso", 38.0)
    pelvis = root.worldbody.add("body", name="pelvis", pos=[0, 0, 0.7])
    pelvis.add("freejoint", name="floating_base")
    pelvis.add("geom", type="box", size=[0.07, 0.11, 0.05], mass=6.0)
    torso = pelvis.add("body", name="torso", pos=[0, 0, 0.08])
    torso.add("joint", name="waist_yaw", axis="0 0 1")
    torso.add("geom", type="box", size=[0.08, 0.13, 0.14], pos=[0.01, 0, 0.15], mass=14.0)
    torso.add("geom", type="sphere", size=[0.07], pos=[0.0, 0, 0.38], mass=2.0)  # head
    torso.add("site", name="imu", pos=[0.03, 0.02, 0.12], quat=[0.9238795, 0.0, 0.0, 0.3826834],
              size=[0.01])  # fmt: skip
    arms = []
    for side, y in (("right", -0.16), ("left", 0.16)):
        arm = torso.add("body", name=f"{side}_arm", pos=[0, y, 0.25])
        arm.add("joint", name=f"{side}_shoulder", axis="0 1 0")
        arm.add("geom", type="capsule", fromto=[0, 0, 0, 0, 0, -0.3], size=[0.025], mass=1.2)
        arms.append(f"{side}_shoulder")
    masses = {"hip_pitch": 2.2, "knee": 1.5, "foot": 0.8, "hip_yaw": 0.4, "hip_roll": 0.4,
              "ankle_pitch": 0.3}  # fmt: skip
    for side, y in (("right", -0.08), ("left", 0.08)):
        _leg(pelvis, side, y, joints, 0.25, 0.25, 0.05, corners, masses, True)
    legs = tuple(f"{s}_{j}" for s in SIDES for j in joints)
    names = ("waist_yaw", *legs)
    model = _finish(root, (*names, *arms), 38.0, "imu")
    return Biped("waist-imu-torso", model, names,
                 {s: tuple(f"{s}_{j}" for j in joints) for s in SIDES}, "imu",
                 ("right_sole", "left_sole"), (corners, corners),
                 fixed_joints=dict.fromkeys(arms, 0.3), waist="waist_yaw")  # fmt: skip


def different_feet_biped() -> Biped:
    """24 kg, hip roll before yaw, a rectangular right and a trapezoidal left foot, foot
    frames as body + offset."""
    joints = ("hip_roll", "hip_yaw", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
    right = np.array([[-0.06, 0.045], [0.09, 0.045], [-0.06, -0.045], [0.09, -0.045]])
    left = np.array([[-0.08, 0.06], [0.13, 0.035], [-0.08, -0.06], [0.13, -0.035]])
    root = _root("different_feet", 24.0)
    pelvis = root.worldbody.add("body", name="base_link", pos=[0, 0, 0.6])
    pelvis.add("freejoint", name="root")
    pelvis.add("geom", type="box", size=[0.08, 0.1, 0.12], pos=[0.01, 0, 0.1], mass=13.0)
    pelvis.add("site", name="imu_link", pos=[-0.02, 0.0, 0.2], size=[0.01])
    masses = {"hip_pitch": 1.6, "knee": 1.0, "foot": 0.6, "hip_yaw": 0.3, "hip_roll": 0.3,
              "ankle_pitch": 0.2}  # fmt: skip
    for side, y, pts in (("right", -0.075, right), ("left", 0.075, left)):
        _leg(pelvis, side, y, joints, 0.22, 0.22, 0.045, pts, masses, False)
    names = tuple(f"{s}_{j}" for s in SIDES for j in joints)
    model = _finish(root, names, 24.0, "imu_link")
    feet = tuple(FootFrame(body=f"{s}_ankle_pitch_link", pos=(0.0, 0.0, -0.045)) for s in SIDES)
    return Biped("different-feet", model, names,
                 {s: tuple(f"{s}_{j}" for j in joints) for s in SIDES}, "imu_link", feet,
                 (right, left))  # fmt: skip


def shared_waist_biped() -> Biped:
    """30 kg, the floating base (and the IMU) on the torso, a waist yaw joint below it
    that both legs hang from: the waist is on both feet's chains (shared)."""
    joints = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
    corners = np.array([[-0.06, 0.045], [0.09, 0.045], [-0.06, -0.045], [0.09, -0.045]])
    root = _root("shared_waist", 30.0)
    torso = root.worldbody.add("body", name="torso", pos=[0, 0, 0.8])
    torso.add("freejoint", name="float")
    torso.add("geom", type="box", size=[0.08, 0.12, 0.13], pos=[0.0, 0, 0.15], mass=15.0)
    torso.add("geom", type="sphere", size=[0.07], pos=[0.0, 0, 0.36], mass=2.0)  # head
    torso.add("site", name="imu", pos=[0.02, 0.01, 0.1], quat=[0.9659258, 0.0, 0.0, 0.258819],
              size=[0.01])  # fmt: skip
    pelvis = torso.add("body", name="pelvis", pos=[0, 0, -0.02])
    pelvis.add("joint", name="waist_yaw", axis="0 0 1")
    pelvis.add("geom", type="box", size=[0.06, 0.1, 0.04], mass=4.0)
    masses = {"hip_pitch": 1.8, "knee": 1.2, "foot": 0.6, "hip_yaw": 0.3, "hip_roll": 0.3,
              "ankle_pitch": 0.2}  # fmt: skip
    for side, y in (("right", -0.08), ("left", 0.08)):
        _leg(pelvis, side, y, joints, 0.24, 0.24, 0.045, corners, masses, True)
    legs = tuple(f"{s}_{j}" for s in SIDES for j in joints)
    names = ("waist_yaw", *legs)
    model = _finish(root, names, 30.0, "imu")
    return Biped("shared-waist", model, names,
                 {s: tuple(f"{s}_{j}" for j in joints) for s in SIDES}, "imu",
                 ("right_sole", "left_sole"), (corners, corners),
                 waist="waist_yaw")  # fmt: skip


def uneven_feet_biped() -> Biped:
    """18 kg, 6-joint legs, four contact points on the right foot and six on the left."""
    joints = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
    right = np.array([[-0.05, 0.04], [0.08, 0.04], [-0.05, -0.04], [0.08, -0.04]])
    left = np.array([[-0.07, 0.03], [0.02, 0.05], [0.11, 0.03], [-0.07, -0.03],
                     [0.02, -0.05], [0.11, -0.03]])  # fmt: skip
    root = _root("uneven_feet", 18.0)
    pelvis = root.worldbody.add("body", name="pelvis", pos=[0, 0, 0.55])
    pelvis.add("freejoint", name="root")
    pelvis.add("geom", type="box", size=[0.07, 0.09, 0.1], pos=[0.0, 0, 0.08], mass=9.5)
    pelvis.add("site", name="imu", pos=[0.01, 0.01, 0.1], size=[0.01])
    masses = {"hip_pitch": 1.3, "knee": 0.8, "foot": 0.5, "hip_yaw": 0.3, "hip_roll": 0.3,
              "ankle_pitch": 0.2}  # fmt: skip
    for side, y, pts in (("right", -0.07, right), ("left", 0.07, left)):
        _leg(pelvis, side, y, joints, 0.2, 0.2, 0.04, pts, masses, True)
    names = tuple(f"{s}_{j}" for s in SIDES for j in joints)
    model = _finish(root, names, 18.0, "imu")
    return Biped("uneven-feet", model, names,
                 {s: tuple(f"{s}_{j}" for j in joints) for s in SIDES}, "imu",
                 ("right_sole", "left_sole"), (right, left))  # fmt: skip


BIPEDS: dict[str, Callable[[], Biped]] = {
    "light-5dof": light_biped,
    "waist-imu-torso": waist_biped,
    "different-feet": different_feet_biped,
    "shared-waist": shared_waist_biped,
    "uneven-feet": uneven_feet_biped,
}


# ------------------------------------------------------------------ the scenario
def _smooth(u: float) -> float:
    """0 -> 1 smoothly (cosine) as u goes 0 -> 1, clipped."""
    u = min(max(u, 0.0), 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * u)


def _pose(b: Biped, t: float, roll_left: float, lift_max: float = 0.3) -> dict[str, float]:
    """Joint targets [rad] at scenario time ``t`` [s]; ``roll_left`` is the hip roll that
    puts the CoM over the left foot."""
    if t < _T_SHIFT:  # two sways of 0.5 Hz (a waist twist of 0.6 Hz), faded in and out
        tau = max(t - _T_SWAY, 0.0)
        env = np.sin(np.pi * tau / (_T_SHIFT - _T_SWAY)) ** 2
        roll = 0.6 * roll_left * env * np.sin(2 * np.pi * 0.5 * tau)
        waist = 0.15 * env * np.sin(2 * np.pi * 0.6 * tau)
    else:  # onto the left foot in 1 s, back after the lift
        roll = roll_left * (_smooth((t - _T_SHIFT) / 1.0) - _smooth((t - _T_BACK) / 1.0))
        waist = 0.0
    lift = lift_max * (_smooth((t - _T_LIFT) / 0.3) - _smooth((t - _T_DOWN + 0.3) / 0.3))
    q = dict(b.fixed_joints)
    if b.waist:
        q[b.waist] = float(waist)
    for side in SIDES:
        bend = b.crouch + (lift if side == "right" else 0.0)
        for j in b.leg_joints[side]:
            kind = j.removeprefix(f"{side}_")
            q[j] = _PITCH.get(kind, 0.0) * bend + _ROLL.get(kind, 0.0) * roll
    return q


def planned_contact(t: float) -> np.ndarray:
    """(2,) bool, the schedule: the right foot planned in the air while it is lifted."""
    return np.array([not (_T_LIFT <= t < _T_DOWN), True])


def _set_pose(model, data, q: dict[str, float]) -> None:
    for name, v in q.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = v


def roll_over_left_foot(b: Biped) -> float:
    """Hip roll [rad] that puts the CoM above the left foot's contact-point centroid
    with the right foot lifted (bisection on the kinematics, base level)."""
    m = b.model
    d = mujoco.MjData(m)
    root = int(m.body_rootid[int(m.geom("left_corner1").bodyid[0])])
    geoms = [m.geom(f"left_corner{k + 1}").id for k in range(len(b.corners[1]))]

    def offset(roll: float) -> float:
        d.qpos[:] = m.qpos0
        _set_pose(m, d, _pose(b, _T_LIFT + 0.5, 0.0) | {
            j: _ROLL.get(j.split("_", 1)[1], 0.0) * roll
            for s in SIDES for j in b.leg_joints[s] if j.split("_", 1)[1] in _ROLL
        })  # fmt: skip
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return float(d.subtree_com[root][1] - np.mean(d.geom_xpos[geoms][:, 1]))

    lo, hi = -0.6, 0.0  # negative roll moves the base toward +y (left)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if offset(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def simulate(b: Biped, duration_s: float = DURATION_S, settle_s: float = 0.5) -> dict:
    """Run the scenario at 1 kHz; returns stacked arrays (T = duration / 1 ms):
    ``accelerometer``, ``gyro`` (T,3) IMU frame, ``imu_quat`` (T,4), ``joint_pos``,
    ``joint_vel``, ``joint_effort`` (T,n) [rad, rad/s, N*m] in ``b.joint_names`` order,
    ``corners`` (T, n_right + n_left) true normal forces [N] (right's first),
    ``true_contact`` and ``planned`` (T,2),
    ``t_s`` (T,); and the simulator's ``qpos`` (T,nq), ``qvel`` (T,nv) and ``qacc``
    (T,nv) for truth checks. Sample k is the state step k starts from with what the
    step computed from it, so ``(qvel[k+1] - qvel[k]) / dt == qacc[k]`` (Euler)."""
    m = b.model
    d = mujoco.MjData(m)
    roll_l = roll_over_left_foot(b)
    act = [m.actuator(a).trnid[0] for a in range(m.nu)]
    names = [m.joint(int(j)).name for j in act]
    _set_pose(m, d, _pose(b, 0.0, roll_l))
    mujoco.mj_kinematics(m, d)
    sole = min(float(d.geom_xpos[g][2]) - SPHERE_R for g in range(m.ngeom)
               if "corner" in (m.geom(g).name or ""))  # fmt: skip
    free = next(j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE)
    d.qpos[m.jnt_qposadr[free] + 2] -= sole - 0.0005
    qa = [m.jnt_qposadr[m.joint(j).id] for j in b.joint_names]
    va = [m.jnt_dofadr[m.joint(j).id] for j in b.joint_names]
    geoms = [[m.geom(f"{s}_corner{k + 1}").id for k in range(len(b.corners[i]))]
             for i, s in enumerate(SIDES)]  # fmt: skip
    n_r = len(geoms[0])
    sens = {k: (m.sensor(k).adr[0], m.sensor(k).dim[0])
            for k in ("accelerometer", "gyro", "imu_quat")}  # fmt: skip
    n_settle, n = int(round(settle_s * 1e3)), int(round(duration_s * 1e3))
    out = {k: [] for k in ("accelerometer", "gyro", "imu_quat", "joint_pos", "joint_vel",
                           "joint_effort", "corners", "planned", "t_s", "qpos", "qvel",
                           "qacc")}  # fmt: skip
    f6 = np.zeros(6)
    for k in range(n_settle + n):
        t = max(0.0, (k - n_settle) * 1e-3)
        q = _pose(b, t, roll_l)
        d.ctrl[:] = [q[j] for j in names]
        # One sample = the state a step starts from and what that step computed from
        # it (sensors, efforts, contacts, qacc: mj_step leaves them in MjData), as a
        # robot measures it. Not an mj_forward after the step: that snapshot pairs the
        # new state with the previous control, a qacc the motion never has, and the
        # velocities differentiated across samples then disagree with it by ~100% RMS.
        qpos, qvel = d.qpos.copy(), d.qvel.copy()
        mujoco.mj_step(m, d)
        if k < n_settle:
            continue
        corners = np.zeros(n_r + len(geoms[1]))  # [right corners, left corners]
        for c in range(d.ncon):
            con = d.contact[c]
            for i in (0, 1):
                for kk, g in enumerate(geoms[i]):
                    if g in (con.geom1, con.geom2):
                        mujoco.mj_contactForce(m, d, c, f6)
                        corners[kk + i * n_r] += f6[0]
        for key, (a, dim) in sens.items():
            out[key].append(np.array(d.sensordata[a : a + dim]))
        out["joint_pos"].append(qpos[qa])
        out["joint_vel"].append(qvel[va])
        out["joint_effort"].append(d.qfrc_actuator[va].copy())
        out["qpos"].append(qpos)
        out["qvel"].append(qvel)
        out["qacc"].append(d.qacc.copy())
        out["corners"].append(corners)
        out["planned"].append(planned_contact(t))
        out["t_s"].append(t)
    rec = {k: np.array(v) for k, v in out.items()}
    c = rec["corners"]
    rec["true_contact"] = np.stack([c[:, :n_r].sum(1), c[:, n_r:].sum(1)], axis=1) > 1.0
    return rec
