"""The compiled core's per-call inputs and outputs (``core_step.run``): reason codes,
the sample checks of ``Sample.problem``, the field views of the flat output buffers,
and the holds and keeps of the last estimate.

Every array here reaches compiled code *borrowed* (`borrow`: a view that owns no
memory): numba reference-counts an owned array with an atomic increment and decrement
each time compiled code passes it on or takes a field of a tuple holding it, which
cost ~20% of a sample; the Python caller keeps the buffers alive for the call.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

from .core_kernels import SC_HAS_LAST
from .core_views import borrow_f1, borrow_f2, borrow_i2, copy1, copy2, copy3, view_f, view_i

# reason codes; ``flag`` adds detail: the field index (`FIELDS`) of a bad sample,
# DAQP's exit flag of a failed solve, the notes (`NOTE_*` bits) of an estimate
OK, FLIGHT, NO_ORIENTATION, QP1_FAILED, QP2_FAILED = 0, 1, 4, 5, 6
NON_FINITE, NO_EFFORT, IMPLAUSIBLE, BAD_RESULT = 7, 8, 9, 10
WARNED = (QP1_FAILED, QP2_FAILED, BAD_RESULT)  # the failures the reference warns of
# the fields a sample check names (``sample._ARRAY_FIELDS`` order, then dt_s)
FIELDS = ("accelerometer", "gyro", "joint_pos", "joint_vel", "joint_effort", "orientation",
          "dt_s")  # fmt: skip
F_ORIENT, F_DT = 5, 6
# notes of an estimate: a flagged foot too high above the other, a flagged foot unloaded
NOTE_R_HIGH, NOTE_L_HIGH, NOTE_R_UNLOADED, NOTE_L_UNLOADED = 1, 2, 4, 8
EQ = 5

Inp = namedtuple("Inp", [
    "accel", "gyro", "joint_pos", "joint_vel", "effort", "orient", "contact", "dt",
    "has_vel", "has_eff", "has_ori",
])  # fmt: skip
Out = namedtuple("Out", [
    "corners", "smoothed", "wrench", "cop", "target", "feet_rot", "world", "solve_s", "aux",
    "contact", "found", "code", "flag", "pattern", "act1", "act2",
])  # fmt: skip


def out_widths(n_total: int, m1: int, m2: int) -> tuple[int, int]:
    """Floats and ints per sample of the flat output buffers (see `outputs`);
    ``n_total``: the corners of both feet."""
    return 2 * n_total + 12 + 4 + 6 + 18 + 12 + 1 + 2, 2 + 1 + 1 + 1 + 2 + m1 + m2


# the single-sample entry point (``core_step.run1``) gets one float64 buffer: the
# sample's float outputs (``wf``), its int outputs (``wi`` int64 words), then its
# scratch (`one_scratch`): the (1, 2) contact flags and (3,) flags as int64, the (1,)
# time step, and the sample's arrays copied in (accelerometer, gyro, orientation (4),
# joint_pos, joint_vel, joint_effort)
@njit(cache=True)
def one_scratch(nj: int) -> int:
    """Words of ``run1``'s scratch for ``nj`` joints."""
    return 2 + 3 + 1 + 3 + 3 + 4 + 3 * nj


def one_width(n_total: int, m1: int, m2: int, nj: int) -> int:
    """Length of ``run1``'s float64 buffer (`out_widths` plus `one_scratch`)."""
    wf, wi = out_widths(n_total, m1, m2)
    return wf + wi + one_scratch(nj)


@njit(cache=True, _nrt=True)
def outputs(out_f, out_i, k, nc, m1, m2):
    """Field views of the flat output buffers, each field one contiguous segment
    (``nc``: the corners of both feet), made from the buffers' addresses (no
    allocation, no reshape: this runs once per call, for single samples too)."""
    a, b = out_f.ctypes.data, out_i.ctypes.data
    f1, f2, f3, f4 = a, a + 8 * k * nc, a + 16 * k * nc, a + 8 * k * (2 * nc + 12)
    f5, f6 = f4 + 8 * k * 4, f4 + 8 * k * 10
    f7 = f6 + 8 * k * 18
    f8 = f7 + 8 * k * 12
    f9 = f8 + 8 * k
    i2, i3 = b + 16 * k, b + 24 * k
    i4, i5 = i3 + 8 * k, i3 + 16 * k
    i6 = i5 + 16 * k
    i7 = i6 + 8 * k * m1
    return Out(
        view_f(f1, (k, nc)), view_f(f2, (k, nc)), view_f(f3, (k, 2, 6)), view_f(f4, (k, 4)),
        view_f(f5, (k, 6)), view_f(f6, (k, 2, 3, 3)), view_f(f7, (k, 2, 2, 3)),
        view_f(f8, (k,)), view_f(f9, (k, 2)),
        view_i(b, (k, 2)), view_i(i2, (k,)), view_i(i3, (k,)), view_i(i4, (k,)),
        view_i(i5, (k, 2)), view_i(i6, (k, m1)), view_i(i7, (k, m2)),
    )  # fmt: skip


@njit(cache=True)
def _check_field(v, lim, is_orient):
    """(0, 0) if the values ``v`` are usable, else (NON_FINITE, 0) or (IMPLAUSIBLE, the
    value that is out of its limit): ``Sample.problem`` for one field. (Only the
    field's values go in: a call that passes the output tuple costs more than the
    check.)"""
    for x in v:
        if not math.isfinite(x):
            return NON_FINITE, 0.0
    if is_orient:
        sq = 0.0
        for x in v:
            sq += x * x
        norm = math.sqrt(sq)
        if abs(norm - 1.0) > lim:
            return IMPLAUSIBLE, norm
        return 0, 0.0
    big = 0.0
    for x in v:
        big = max(big, abs(x))
    if big > lim:
        return IMPLAUSIBLE, big
    return 0, 0.0


@njit(cache=True)
def problem(inp, lim, flag, aux, i):
    """Sample ``i`` checked as ``Sample.problem`` does (``lim``: the `InputLimits` in
    `FIELDS` order, then max dt); returns the code (0: usable) and sets ``flag[i]``
    (and ``aux[i, 0]``, the implausible value) of the outputs (`Out`)."""
    fields = (inp.accel[i], inp.gyro[i], inp.joint_pos[i], inp.joint_vel[i], inp.effort[i],
              inp.orient[i])  # fmt: skip
    used = (True, True, True, inp.has_vel, inp.has_eff, inp.has_ori)
    for j in range(6):
        if used[j]:
            code, value = _check_field(fields[j], lim[j], j == F_ORIENT)
            if code:
                flag[i] = j
                if code == IMPLAUSIBLE:
                    aux[i, 0] = value
                return code
    dt = inp.dt[i]
    flag[i] = F_DT
    if not math.isfinite(dt):
        return NON_FINITE
    if not lim[F_DT] <= dt <= lim[F_DT + 1]:
        aux[i, 0] = dt
        return IMPLAUSIBLE
    flag[i] = 0
    return 0


@njit(cache=True)
def hold(s, o, i, code):
    """Row ``i`` of the outputs: the last estimate, ``found=False``, reason ``code``."""
    copy1(o.corners[i], s.corners)
    copy1(o.smoothed[i], s.smoothed)
    copy2(o.wrench[i], s.wrench)
    copy1(o.cop[i], s.cop)
    copy1(o.contact[i], s.contact)
    copy1(o.target[i], s.target)
    copy3(o.feet_rot[i], s.feet_rot)
    copy1(o.act1[i], s.act1)
    copy1(o.act2[i], s.act2)
    copy1(o.pattern[i], s.pattern)
    o.found[i] = 0
    o.code[i] = code
    o.solve_s[i] = 0.0
    world(o, i)


@njit(cache=True)
def world(o, i):
    """World-axes force and moment of each foot of row ``i`` (``R_i F_i``, ``R_i M_i``)."""
    for ft in range(2):
        for part in range(2):
            for r in range(3):
                acc = 0.0
                for c in range(3):
                    acc += o.feet_rot[i, ft, r, c] * o.wrench[i, ft, 3 * part + c]
                o.world[i, part, ft, r] = acc


@njit(cache=True)
def keep(s, o, i):
    """Row ``i`` becomes the last estimate (what a later hold returns)."""
    copy1(s.corners, o.corners[i])
    copy1(s.smoothed, o.smoothed[i])
    copy2(s.wrench, o.wrench[i])
    copy1(s.cop, o.cop[i])
    copy1(s.contact, o.contact[i])
    copy1(s.target, o.target[i])
    copy3(s.feet_rot, o.feet_rot[i])
    copy1(s.act1, o.act1[i])
    copy1(s.act2, o.act2[i])
    copy1(s.pattern, o.pattern[i])
    s.sc[SC_HAS_LAST] = 1.0


@njit(cache=True, _nrt=True)
def inputs(accel, gyro, joint_pos, joint_vel, effort, orient, contact, dt, flags):
    """The batch's input arrays, borrowed, as an `Inp`."""
    return Inp(borrow_f2(accel), borrow_f2(gyro), borrow_f2(joint_pos), borrow_f2(joint_vel),
               borrow_f2(effort), borrow_f2(orient), borrow_i2(contact), borrow_f1(dt),
               flags[0] != 0, flags[1] != 0, flags[2] != 0)  # fmt: skip
