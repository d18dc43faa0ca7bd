"""A small 12-DoF test biped (independent of suralp_env) and helpers to simulate it.

Box trunk with a free joint "root" and an IMU site (rotated, off-centre, to exercise
the frame handling); two 6-DoF legs (hip yaw/roll/pitch, knee, ankle pitch/roll); each
foot touches the floor only through four corner spheres whose lowest points lie on the
sole plane of the foot site (the foot frame) at the paper's Table I positions.
"""

from __future__ import annotations

import mujoco
import numpy as np

CORNERS = np.array([[-0.110, 0.0675], [0.122, 0.0675], [-0.110, -0.0675], [0.122, -0.0675]])
LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
JOINTS = tuple(f"{s}_{j}" for s in ("right", "left") for j in LEG)
SPHERE_R = 0.01


def _leg(side: str, y: float) -> str:
    c = "".join(
        f'<geom name="{side}_corner{k + 1}" type="sphere" size="{SPHERE_R}" '
        f'pos="{x} {yy} {-0.124 + SPHERE_R}" contype="1" conaffinity="1" mass="0.01"/>'
        for k, (x, yy) in enumerate(CORNERS)
    )
    return f"""
    <body name="{side}_hip" pos="0 {y} -0.12">
      <joint name="{side}_hip_yaw" axis="0 0 1"/>
      <geom type="sphere" size="0.04" mass="1.0"/>
      <body name="{side}_hip_roll_link">
        <joint name="{side}_hip_roll" axis="1 0 0"/>
        <geom type="sphere" size="0.04" mass="1.0"/>
        <body name="{side}_thigh">
          <joint name="{side}_hip_pitch" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.28" size="0.04" mass="5.0"/>
          <body name="{side}_shank" pos="0 0 -0.28">
            <joint name="{side}_knee" axis="0 1 0"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.27" size="0.035" mass="3.0"/>
            <body name="{side}_ankle" pos="0 0 -0.27">
              <joint name="{side}_ankle_pitch" axis="0 1 0"/>
              <geom type="sphere" size="0.03" mass="0.5"/>
              <body name="{side}_foot">
                <joint name="{side}_ankle_roll" axis="1 0 0"/>
                <geom type="box" size="0.116 0.07 0.02" pos="0.006 0 -0.1" mass="1.5"
                      contype="0" conaffinity="0"/>
                <site name="{side}_sole" pos="0 0 -0.124" size="0.01"/>
                {c}
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""


def biped_xml(trunk_com_x: float = 0.0) -> str:
    """MJCF of the test biped; ``trunk_com_x`` [m] shifts the trunk's mass forward."""
    acts = "".join(f'<position name="{j}" joint="{j}" kp="3000" kv="60"/>' for j in JOINTS)
    return f"""
<mujoco model="test_biped">
  <option timestep="0.001" integrator="Euler"/>
  <default>
    <joint damping="1" armature="0.5"/>
    <geom friction="1 0.005 0.0001" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" contype="1" conaffinity="1"/>
    <body name="trunk" pos="0 0 0.81">
      <freejoint name="root"/>
      <geom type="box" size="0.1 0.15 0.15" pos="{trunk_com_x} 0 0.1" mass="30"/>
      <site name="imu" pos="0.03 0.02 0.1" quat="0.9238795 0 0 0.3826834" size="0.02"/>
      {_leg("right", -0.09)}
      {_leg("left", 0.09)}
    </body>
  </worldbody>
  <actuator>{acts}</actuator>
  <sensor>
    <accelerometer name="accelerometer" site="imu"/>
    <gyro name="gyro" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
  </sensor>
</mujoco>"""


def load_model(trunk_com_x: float = 0.0) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(biped_xml(trunk_com_x))


def corner_normal_forces(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """True per-corner normal forces (8,) [N], [right 1-4, left 1-4], from
    ``mj_contactForce`` (contact frame, normal first)."""
    out = np.zeros(8)
    names = [f"{s}_corner{k}" for s in ("right", "left") for k in range(1, 5)]
    ids = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n): i for i, n in enumerate(names)}
    f6 = np.zeros(6)
    for c in range(data.ncon):
        con = data.contact[c]
        for g in (con.geom1, con.geom2):
            if g in ids:
                mujoco.mj_contactForce(model, data, c, f6)
                out[ids[g]] += f6[0]
    return out


def sensor(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
    a = model.sensor_adr[i]
    return np.array(data.sensordata[a : a + model.sensor_dim[i]])


def joint_state(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    qa = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINTS]
    va = [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINTS]
    return np.array(data.qpos[qa]), np.array(data.qvel[va])


def contact_wrench_about(model: mujoco.MjModel, data: mujoco.MjData, point: np.ndarray):
    """True total ground force (3,) [N] on the robot, world axes, and its moment (3,)
    [N*m] about ``point`` (3,) world, summed over all contacts."""
    force, moment = np.zeros(3), np.zeros(3)
    f6 = np.zeros(6)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    for c in range(data.ncon):
        con = data.contact[c]
        mujoco.mj_contactForce(model, data, c, f6)
        # frame rows are the contact axes; the force acts on geom2, from geom1
        f = con.frame.reshape(3, 3).T @ f6[:3]
        if con.geom2 == floor:
            f = -f
        force += f
        moment += np.cross(con.pos - point, f)
    return force, moment


def simulate(model: mujoco.MjModel, steps: int, settle: int = 800, targets=None):
    """Run the biped ``settle`` + ``steps`` steps; record after ``settle``.

    ``targets(t_s) -> (12,)`` joint position targets [rad] (default zeros). A sample is
    the state a step starts from and what that step computed from it (sensors, efforts,
    contacts, CoM: ``mj_step`` leaves them in MjData), as a robot measures it and as
    the env records. Not an ``mj_forward`` after the step: that pairs the new state with
    the previous step's control.

    Returns:
        list of dicts with ``accelerometer``, ``gyro``, ``imu_quat``, ``joint_pos``,
        ``joint_vel``, ``joint_effort`` (12,) actuator torques [N*m], ``corners`` (8,)
        true normal forces, ``force``/``moment`` true
        ground wrench about the CoM (world), ``com`` (3,).
    """
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root = model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")]
    out = []
    for k in range(settle + steps):
        t = k * model.opt.timestep
        data.ctrl[:] = 0.0 if targets is None or k < settle else targets(t - settle * 1e-3)
        q, qd = joint_state(model, data)  # the state the step starts from
        mujoco.mj_step(model, data)
        if k < settle:
            continue
        com = np.array(data.subtree_com[root])
        force, moment = contact_wrench_about(model, data, com)
        out.append(dict(
            accelerometer=sensor(model, data, "accelerometer"), gyro=sensor(model, data, "gyro"),
            imu_quat=sensor(model, data, "imu_quat"), joint_pos=q, joint_vel=qd,
            joint_effort=np.array(data.actuator_force),
            corners=corner_normal_forces(model, data), force=force, moment=moment, com=com,
        ))  # fmt: skip
    return out
