"""Kinematic structure of a floating-base MuJoCo model: its free joint, the chains of
joints from the floating base down to a body, and the two legs.

A leg is the chain of degrees of freedom (DoFs) from the free-joint body to a foot's
body, of any length. DoFs on both feet's chains (a waist, a spine) are *shared*; the
others are the leg's *own*. Everything here is found once, from the model, and kept
as plain integer arrays (what a compiled per-sample core needs).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .errors import ConfigError

FREE = int(mujoco.mjtJoint.mjJNT_FREE)
BALL = int(mujoco.mjtJoint.mjJNT_BALL)
ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
_NQ = {FREE: 7, BALL: 4, ONE_DOF[0]: 1, ONE_DOF[1]: 1}
_NV = {FREE: 6, BALL: 3, ONE_DOF[0]: 1, ONE_DOF[1]: 1}


def name_of(model: mujoco.MjModel, objtype: mujoco.mjtObj, i: int) -> str:
    """The element's name, or ``"#<id>"`` for an unnamed one."""
    return mujoco.mj_id2name(model, objtype, i) or f"#{i}"


def element_id(model: mujoco.MjModel, objtype: mujoco.mjtObj, name: str, what: str) -> int:
    """Id of the element ``name`` of type ``objtype``; ConfigError naming it if absent."""
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise ConfigError(f"model has no {what} named {name!r}")
    return int(i)


def find_free_joint(model: mujoco.MjModel, name: str | None = None) -> int:
    """Id of the floating base's free joint: ``name`` if given, else the model's only
    free joint (named or not).

    Raises:
        ConfigError: no such joint, not a free joint, or several free joints and no name.
    """
    if name is not None:
        jid = element_id(model, mujoco.mjtObj.mjOBJ_JOINT, name, "joint")
        if int(model.jnt_type[jid]) != FREE:
            raise ConfigError(f"joint {name!r} is not a free joint")
        return jid
    free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == FREE]
    if not free:
        raise ConfigError("model has no free joint: the estimator needs a floating base")
    if len(free) > 1:
        names = [name_of(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in free]
        raise ConfigError(f"model has {len(free)} free joints {names}: name the robot's one")
    return free[0]


def joint_nq(model: mujoco.MjModel, j: int) -> int:
    """Number of qpos entries of joint ``j``."""
    return _NQ[int(model.jnt_type[j])]


def path_to_body(model: mujoco.MjModel, root_body: int, body: int) -> list[int]:
    """Bodies from just below ``root_body`` down to ``body`` (empty if ``body`` is the root).

    Raises:
        ConfigError: ``body`` is not ``root_body`` or one of its descendants.
    """
    path = []
    b = int(body)
    while b != root_body:
        if b == 0:
            bname = name_of(model, mujoco.mjtObj.mjOBJ_BODY, int(body))
            rname = name_of(model, mujoco.mjtObj.mjOBJ_BODY, root_body)
            raise ConfigError(f"body {bname!r} is not below the floating base {rname!r}")
        path.append(b)
        b = int(model.body_parentid[b])
    return path[::-1]


def chain_joints(model: mujoco.MjModel, root_body: int, body: int) -> list[int]:
    """Joints between the floating base and ``body`` (the base's own joint excluded),
    ordered from the base down."""
    out = []
    for b in path_to_body(model, root_body, body):
        adr, num = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        out += list(range(adr, adr + num))
    return out


def chain_dofs(model: mujoco.MjModel, root_body: int, body: int) -> np.ndarray:
    """DoF indices (k,) int of `chain_joints`, base first."""
    dofs: list[int] = []
    for j in chain_joints(model, root_body, body):
        adr = int(model.jnt_dofadr[j])
        dofs += list(range(adr, adr + _NV[int(model.jnt_type[j])]))
    return np.array(dofs, dtype=int)


@dataclass(frozen=True)
class LegChains:
    """The two legs [right, left] as DoF index arrays (model DoF numbering).

    Attributes:
        dofs: per leg (k_i,) int, every DoF from the base to the foot body, base first.
        own: per leg (o_i,) int, its DoFs that are not on the other leg's chain.
        shared: (s,) int, DoFs on both chains (a waist between the base and the hips).
        rank: per leg, the rank of its own DoFs' 6 x o_i foot Jacobian at the reference
            pose: how many wrench components its joint efforts alone determine (6 for a
            6-joint leg; 5 for a 5-joint leg, the missing one taken as zero).
    """

    dofs: tuple[np.ndarray, np.ndarray]
    own: tuple[np.ndarray, np.ndarray]
    shared: np.ndarray
    rank: tuple[int, int]


def leg_chains(
    model: mujoco.MjModel, root_body: int, foot_bodies: tuple[int, int], jacobian
) -> LegChains:
    """The legs' chains of ``model``; ``jacobian(i) -> (6, nv)`` is the foot-``i`` frame's
    Jacobian [linear; angular] at the reference pose (for the ranks)."""
    dofs = tuple(chain_dofs(model, root_body, b) for b in foot_bodies)
    both = set(dofs[0].tolist()) & set(dofs[1].tolist())
    shared = np.array(sorted(both), dtype=int)
    own = tuple(np.array([x for x in d.tolist() if x not in both], dtype=int) for d in dofs)
    rank = []
    for i in (0, 1):
        rank.append(int(np.linalg.matrix_rank(jacobian(i)[:, own[i]])) if own[i].size else 0)
    return LegChains(dofs=dofs, own=own, shared=shared, rank=(rank[0], rank[1]))
