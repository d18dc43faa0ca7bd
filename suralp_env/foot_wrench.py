"""The feet's true contact wrench and CoP from recorded sensor rows, compiled.

`foot_wrench` turns the rows of one env step (n 1 kHz samples) into the
wrench-derived truth of `SuralpPhysics.truth`: the net ground force on each
foot, its moment about the foot-frame origin in foot axes, the CoP, the
contact flags and Newton's CoM acceleration. It is one numba-compiled loop
(~2 us for 10 rows, where the same arithmetic as numpy array expressions costs
~40 us in call overhead alone), cached on disk by numba (``cache=True``) so a
process compiles it once per install, not once per run.

`foot_wrench_reference` is the same computation in numpy, the readable
definition: the tests hold the kernel to it bit for bit (same operations in the
same order, no fused multiply-add, sums of three terms as (((0 + a) + b) + c),
which is how numpy reduces a length-3 axis, signed zeros included). Without
numba the reference runs.

Row layout (`SuralpPhysics` slices): per foot, the ``contact`` sensor's 10
values (found, force (3), torque (3), point (3), world frame: the reaction on
the ground, so the foot's force is minus it) and the sole frame's 16 (position
(3), quaternion (4), x/y/z axes in world (9)).
"""

from __future__ import annotations

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a dependency; the reference runs
    njit = None

WRENCH_KEYS = ("foot_force_in_world", "foot_moment_in_foot", "cop_in_foot", "contact", "com_acc")
"""Truth keys computed here, in the order `foot_wrench` returns them."""


def foot_wrench_reference(
    rows: np.ndarray,
    contact_cols: slice,
    frame_cols: slice,
    push_force: np.ndarray,
    total_mass: float,
    gravity: np.ndarray,
    min_normal_force: float,
) -> tuple[np.ndarray, ...]:
    """Numpy definition of `foot_wrench` (same arguments, same results)."""
    n = rows.shape[0]
    fc = rows[:, contact_cols].reshape(n, 2, 10)  # found, force, torque, point
    frames = rows[:, frame_cols].reshape(n, 2, 16)
    sole_pos = frames[..., 0:3]
    axes = frames[..., 7:16].reshape(n, 2, 3, 3)  # axes[..., i, :]: foot axis i in world
    force = -fc[..., 1:4]
    r = fc[..., 7:10] - sole_pos  # moment about the sole origin: r x force - torque
    moment_world = np.empty_like(r)
    moment_world[..., 0] = r[..., 1] * force[..., 2] - r[..., 2] * force[..., 1]
    moment_world[..., 1] = r[..., 2] * force[..., 0] - r[..., 0] * force[..., 2]
    moment_world[..., 2] = r[..., 0] * force[..., 1] - r[..., 1] * force[..., 0]
    moment_world -= fc[..., 4:7]
    moment_foot = (axes * moment_world[..., None, :]).sum(axis=-1)
    fz_foot = (axes[..., 2, :] * force).sum(axis=-1)
    loaded = (fc[..., 0] > 0) & (fz_foot > min_normal_force)
    inv = np.where(loaded, 1.0 / np.where(loaded, fz_foot, 1.0), 0.0)
    cop = np.empty((n, 2, 2))
    cop[..., 0] = -moment_foot[..., 1] * inv
    cop[..., 1] = moment_foot[..., 0] * inv
    com_acc = (force[:, 0] + force[:, 1] + push_force) / total_mass + gravity
    return force, moment_foot, cop.reshape(n, 4), loaded, com_acc


def _kernel(rows, c0, f0, push, total_mass, gravity, min_fz, force, moment, cop, loaded, acc):
    for i in range(rows.shape[0]):
        for f in range(2):
            b = c0 + 10 * f
            o = f0 + 16 * f
            fx = -rows[i, b + 1]
            fy = -rows[i, b + 2]
            fz = -rows[i, b + 3]
            rx = rows[i, b + 7] - rows[i, o]
            ry = rows[i, b + 8] - rows[i, o + 1]
            rz = rows[i, b + 9] - rows[i, o + 2]
            mx = (ry * fz - rz * fy) - rows[i, b + 4]
            my = (rz * fx - rx * fz) - rows[i, b + 5]
            mz = (rx * fy - ry * fx) - rows[i, b + 6]
            force[i, f, 0] = fx
            force[i, f, 1] = fy
            force[i, f, 2] = fz
            for k in range(3):  # foot axis k (world) . moment, summed as numpy does
                ax, ay, az = rows[i, o + 7 + 3 * k], rows[i, o + 8 + 3 * k], rows[i, o + 9 + 3 * k]
                moment[i, f, k] = ((0.0 + ax * mx) + ay * my) + az * mz
            ax, ay, az = rows[i, o + 13], rows[i, o + 14], rows[i, o + 15]
            normal = ((0.0 + ax * fx) + ay * fy) + az * fz
            on = rows[i, b] > 0 and normal > min_fz
            loaded[i, f] = on
            inv = 1.0 / normal if on else 0.0
            cop[i, 2 * f] = -moment[i, f, 1] * inv
            cop[i, 2 * f + 1] = moment[i, f, 0] * inv
        for k in range(3):
            acc[i, k] = (force[i, 0, k] + force[i, 1, k] + push[i, k]) / total_mass + gravity[k]


_compiled = None if njit is None else njit(cache=True, nogil=True)(_kernel)


def foot_wrench(
    rows: np.ndarray,
    contact_cols: slice,
    frame_cols: slice,
    push_force: np.ndarray,
    total_mass: float,
    gravity: np.ndarray,
    min_normal_force: float,
) -> tuple[np.ndarray, ...]:
    """Wrench truth of ``rows`` (n, nsensordata) (see the module docstring).

    Args:
        rows: recorded ``MjData.sensordata`` rows, float64.
        contact_cols, frame_cols: the columns of both feet's contact sensors (2 x 10)
            and sole frames (2 x 16).
        push_force: (n, 3) N applied at the trunk, world axes.
        total_mass: whole-robot mass, kg; gravity: (3,) m/s^2.
        min_normal_force: a foot carrying less (N, along its sole normal) is unloaded.

    Returns:
        foot force (n, 2, 3) N world axes, moment about the sole origin (n, 2, 3) N m
        foot axes, CoP (n, 4) m [x_R, y_R, x_L, y_L] (0 when unloaded), loaded (n, 2)
        bool, CoM acceleration (n, 3) m/s^2 world (the order of `WRENCH_KEYS`).
    """
    if _compiled is None:
        return foot_wrench_reference(
            rows, contact_cols, frame_cols, push_force, total_mass, gravity, min_normal_force
        )
    n = rows.shape[0]
    force, moment = np.empty((n, 2, 3)), np.empty((n, 2, 3))
    cop, loaded, acc = np.empty((n, 4)), np.empty((n, 2), dtype=bool), np.empty((n, 3))
    _compiled(
        rows, contact_cols.start, frame_cols.start, push_force, float(total_mass), gravity,
        float(min_normal_force), force, moment, cop, loaded, acc,
    )  # fmt: skip
    return force, moment, cop, loaded, acc
