"""`RobotDescription.describe`: what the estimator found in a model, as text."""

from __future__ import annotations

import mujoco
import numpy as np

from .chains import name_of

_BODY, _JOINT = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT


def describe_robot(robot) -> str:
    """Lines describing ``robot`` (a `RobotDescription`); MuJoCo details if it has them."""
    from .effort import leg_chains_of  # local: effort imports dynamics imports robot

    lines = [f"mass {robot.mass:.3f} kg, weight {robot.weight_n:.1f} N, friction "
             f"{robot.friction}, gravity {robot.gravity.tolist()}"]  # fmt: skip
    kin = robot.kinematics
    if hasattr(kin, "root_body"):
        m = kin.model
        lines.append(f"floating base: joint {kin.root_joint!r} on body "
                     f"{name_of(m, _BODY, kin.root_body)!r}")  # fmt: skip
        imu_body = name_of(m, _BODY, kin.imu_body)
        where = "on the base" if kin.imu_on_root else f"below joints {list(kin.imu_chain)}"
        lines.append(f"IMU: site {kin.imu_site!r} on body {imu_body!r}, {where}")
        lines.append(f"estimated joints ({kin.n_joints}, Sample.joint_pos order): "
                     f"{list(kin.joint_names)}")  # fmt: skip
        if kin.fixed_joints:
            fixed = {k: v.tolist() for k, v in kin.fixed_joints.items()}
            lines.append(f"fixed joints: {fixed}")
        if kin.held_at_qpos0:
            lines.append(f"WARNING held at qpos0 (neither estimated nor fixed): "
                         f"{list(kin.held_at_qpos0)}")  # fmt: skip
        chains = leg_chains_of(kin)
        dof_joint = {int(m.jnt_dofadr[j]): name_of(m, _JOINT, j) for j in range(m.njnt)}
        for i, side in enumerate(("right", "left")):
            foot = kin.foot_sites[i]
            frame = foot if isinstance(foot, str) else (f"body {foot.body!r} + pos "
                                                        f"{list(foot.pos)}")  # fmt: skip
            own = [dof_joint.get(int(d), f"dof{d}") for d in chains.own[i]]
            lines.append(f"{side} leg: {len(own)} own joints {own}, rank {chains.rank[i]}"
                         f"; foot frame {frame!r}")  # fmt: skip
        if chains.shared.size:
            shared = [dof_joint.get(int(d), f"dof{d}") for d in chains.shared]
            lines.append(f"shared by both legs: {shared}")
    for i, side in enumerate(("right", "left")):
        pts = np.round(robot.contact_points[i], 4).tolist()
        lines.append(f"{side} contact points (foot frame, m): {pts}")
    return "\n".join(lines)
