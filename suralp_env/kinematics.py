"""Analytic inverse kinematics of one 6-DoF leg (Kajita's closed form, our axes).

Chain from the trunk: hip yaw (z), hip roll (x), hip pitch (y) about one point,
the thigh (length A) down to the knee (y), the shank (length B) down to the ankle
pitch (y) and roll (x) about one point, the foot below. With every angle zero
the leg hangs straight down. A positive knee angle bends the knee.

Derivation (see ``docs/model.md``): with r the hip position relative to the
ankle in foot axes, r = Rx(-q6) [A sin(-q4-q5) + B sin(-q5), 0, A cos(q4+q5) +
B cos(q5)], which gives the knee from |r|, the ankle roll from (r_y, r_z) and
the ankle pitch from the planar two-link triangle; the hip angles then follow
from R_trunk^T R_foot Rx(-q6) Ry(-q4-q5) = Rz(q1) Rx(q2) Ry(q3).
"""

from __future__ import annotations

import numpy as np


class UnreachableError(ValueError):
    """The requested foot pose is beyond the leg's reach."""


def leg_ik(
    hip_pos: np.ndarray,
    ankle_pos: np.ndarray,
    foot_rot: np.ndarray | None,
    trunk_rot: np.ndarray | None,
    upper_leg_m: float,
    lower_leg_m: float,
    *,
    clip_reach: bool = True,
) -> np.ndarray:
    """Joint angles of one leg for given hip and ankle points (vectorised).

    Args:
        hip_pos: (..., 3) hip joint centre in world, m.
        ankle_pos: (..., 3) ankle joint centre in world, m.
        foot_rot: (..., 3, 3) foot orientation in world (None: flat, no yaw).
        trunk_rot: (..., 3, 3) trunk orientation in world (None: upright, no yaw).
        upper_leg_m, lower_leg_m: thigh and shank lengths, m.
        clip_reach: stretch to the straight leg when out of reach instead of raising.

    Returns:
        (..., 6) angles [hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll], rad.
    """
    hip_pos = np.asarray(hip_pos, dtype=float)
    ankle_pos = np.asarray(ankle_pos, dtype=float)
    shape = np.broadcast_shapes(hip_pos.shape, ankle_pos.shape)
    eye = np.broadcast_to(np.eye(3), shape[:-1] + (3, 3))
    rf = eye if foot_rot is None else np.broadcast_to(foot_rot, shape[:-1] + (3, 3))
    rt = eye if trunk_rot is None else np.broadcast_to(trunk_rot, shape[:-1] + (3, 3))
    a, b = upper_leg_m, lower_leg_m
    d = hip_pos - ankle_pos
    r = np.einsum("...ji,...j->...i", rf, d)  # R_foot^T (hip - ankle)
    c = np.linalg.norm(r, axis=-1)
    cos_knee = (c**2 - a**2 - b**2) / (2 * a * b)
    if not clip_reach and np.any(np.abs(cos_knee) > 1 + 1e-12):
        raise UnreachableError(f"hip-ankle distance {c.max():.4f} m beyond reach {a + b} m")
    q4 = np.arccos(np.clip(cos_knee, -1.0, 1.0))
    q6 = np.arctan2(r[..., 1], r[..., 2])
    k1 = a * np.cos(q4) + b
    k2 = a * np.sin(q4)
    q5 = np.arctan2(-r[..., 0], np.hypot(r[..., 1], r[..., 2])) - np.arctan2(k2, k1)
    # R = R_trunk^T R_foot Rx(-q6) Ry(-(q4 + q5)) = Rz(q1) Rx(q2) Ry(q3)
    rel = np.einsum("...ji,...jk->...ik", rt, rf)
    rel = rel @ _rot_x(-q6) @ _rot_y(-(q4 + q5))
    q1 = np.arctan2(-rel[..., 0, 1], rel[..., 1, 1])
    q2 = np.arctan2(rel[..., 2, 1], np.hypot(rel[..., 0, 1], rel[..., 1, 1]))
    q3 = np.arctan2(-rel[..., 2, 0], rel[..., 2, 2])
    return np.stack([q1, q2, q3, q4, q5, q6], axis=-1)


def _rot_x(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1] = c
    out[..., 1, 2] = -s
    out[..., 2, 1] = s
    out[..., 2, 2] = c
    return out


def _rot_y(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 2] = s
    out[..., 1, 1] = 1.0
    out[..., 2, 0] = -s
    out[..., 2, 2] = c
    return out
