"""How the compiled core's parameters and state reach compiled code in one argument.

Passing ~140 arrays to a numba function costs ~20 us per call in argument unboxing
alone (measured here), more than the whole compiled sample. So every array the core
keeps (parameters, filter state, the ``MjData`` buffers of the reference objects) is
described once in a *table*: an (N, 5) int64 array of rows ``[address, kind, s0, s1,
s2]`` (scalars: ``s0`` holds an int, or the index of a float in ``ftab``). Compiled code
rebuilds the named tuples below from the table, field by field in declaration order
(`unpack`); each row's kind is checked, so a packing mistake raises instead of
reading the wrong memory. The Python objects owning the arrays must stay alive as long
as the table is used (``compiled.CompiledCore`` keeps them).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

Cfg = namedtuple("Cfg", [
    "dyn_mode", "contact_est", "orient_src", "has_dyn", "has_effort", "n_r", "n_l", "qp2_exact",
    "project", "fast_path", "paper_cop_sign", "mass", "kp", "ki", "g_norm", "gate",
    "linear_factor", "qp1_weight", "share_weight", "min_force", "kal_q", "kal_r",
    "max_flag_h", "gravity", "limits",
])  # fmt: skip
Kin = namedtuple("Kin", [
    "m", "d", "qpos", "xpos", "xmat", "site_xpos", "site_xmat", "subtree_com",
    "root_qposadr", "joint_qposadr", "imu_site", "imu_on_root", "root_from_imu_conj",
    "foot_site_ids", "foot_body_ids", "foot_pos_in_body", "foot_rot_in_body", "root_body",
])  # fmt: skip
Dyn = namedtuple("Dyn", [
    "m", "d", "qpos", "qvel", "qacc", "qfrc", "xmat", "xpos", "site_xpos", "site_xmat",
    "subtree_com", "xipos", "root_qposadr", "root_dofadr", "joint_qposadr", "joint_dofadr",
    "r_root_imu", "imu_pos_in_root", "qdd_cutoff", "alpha_cutoff", "jacp", "jacr", "acc6",
    "use_rne", "armature",
])  # fmt: skip
DynState = namedtuple("DynState", ["prev_q", "prev_qd", "prev_w", "qdd", "alpha"])
Effort = namedtuple("Effort", [
    "nv", "row_scale", "joint_dofs", "g", "b", "prior_r0", "prior_k", "prior_scale",
    "leg_dofs", "leg_n", "feet_pos", "feet_rot", "jacp", "jacr", "ext_sigma",
])  # fmt: skip
# points (2, max count, 2) padded past each foot's ``npts`` (2,) [n_right, n_left]
Contact = namedtuple("Contact", ["points", "npts", "th", "state", "low", "win", "on_n"])
QP1 = namedtuple("QP1", [
    "nfeet", "feet", "m", "a", "lower", "upper", "sense", "p", "q", "x", "lam", "ws", "c",
    "ce", "buf",
])  # fmt: skip
QP2 = namedtuple("QP2", [
    "nv", "m", "p", "a", "lower", "upper", "sense", "ct", "scale", "lin", "rlen", "lo", "up",
    "rhs", "q", "x", "lam", "ws", "buf",
])  # fmt: skip
Hull = namedtuple("Hull", ["k", "normals", "offsets", "verts"])
State = namedtuple("State", [
    "sc", "kal_x", "corners", "smoothed", "wrench", "cop", "contact", "target", "feet_rot",
    "act1", "act2", "pattern",
])  # fmt: skip
# scratch of one sample, owned by ``compiled.CompiledCore`` (no array is allocated in the
# compiled sample loop: an allocation there and the reference counting of an owned array
# passed between compiled functions cost ~40% of the sample). ``nj``: joints, ``nl``: the
# longer leg's DoFs; every field is written before it is read in a sample, but for
# ``leg``, zeroed at the start of each call (its value when no effort rows are built).
Work = namedtuple("Work", [
    "quat",  # (4,) world <- IMU
    "root_q",  # (4,) world <- root
    "rot9",  # (9,) world <- IMU rotation
    "id_target",  # (6,) inverse-dynamics ground wrench
    "fp", "fr",  # (2, 3), (2, 3, 3) foot poses
    "leg",  # (2, 6) each leg's own wrench (effort rows)
    "lfz", "loaded_fz", "heights",  # (2,) each
    "cflag",  # (2,) int64 contact flags
    "rel",  # (4,) a relative quaternion
    "m3", "w_body", "dw", "v3", "w_world",  # (3,) each
    "v4",  # (4, 3): products with the root rotation
    "r33",  # (3, 3) world <- root
    "qd", "dqd",  # (nj,) joint speeds, their change / dt
    "leg_a", "leg_a2",  # (nl, 6) a leg's rows and their copy for the LU solve
    "leg_rhs", "leg_rhs2",  # (nl,)
    "chol",  # (12, 12) QP 1's Cholesky factor
    "share",  # (12,) QP 1's load-share row
    "cp",  # (4,) CoPs into the hulls
    "h63", "gram", "vec", "proj", "w6", "tmp6",  # push-force elimination
])  # fmt: skip
# the parts of the groups one kernel uses, built once per call (``core_step.run``,
# `parts`): a named tuple reaches a compiled function that is not inlined as one
# argument per field of each of its arrays (and a reference-count call per array), so
# the kernels called every sample get the fields they read (the same names: their
# code is unchanged), not whole groups (``Work`` alone has 34 arrays)
DynWork = namedtuple("DynWork", ["qd", "w_body", "w_world", "dw", "dqd", "v3", "m3", "r33",
                                 "v4"])  # fmt: skip
EffortWork = namedtuple("EffortWork", ["leg_a", "leg_a2", "leg_rhs", "leg_rhs2", "h63", "gram",
                                       "vec", "proj", "w6", "tmp6"])  # fmt: skip
KinDyn = namedtuple("KinDyn", ["imu_on_root", "imu_site", "root_body"])
KinFeet = namedtuple("KinFeet", ["foot_site_ids", "foot_body_ids", "foot_pos_in_body",
                                 "foot_rot_in_body", "root_body"])  # fmt: skip
DynEffort = namedtuple("DynEffort", ["m", "d", "qfrc", "xpos", "xmat", "site_xpos", "site_xmat",
                                     "xipos", "root_dofadr"])  # fmt: skip
LegRows = namedtuple("LegRows", ["leg_dofs", "leg_n"])
QP1Rows = namedtuple("QP1Rows", ["nfeet", "feet", "p", "q", "c", "ce"])
QP1Check = namedtuple("QP1Check", ["a", "lower", "upper", "sense", "p", "q", "x", "lam"])
CfQP1 = namedtuple("CfQP1", ["share_weight", "linear_factor", "qp1_weight"])
CfQP2 = namedtuple("CfQP2", ["fast_path", "n_r", "project", "qp2_exact"])
Parts = namedtuple("Parts", ["wd", "we", "kd", "kf", "dye", "legs", "q1r", "q1c", "cq1", "cq2"])
GROUPS = (Cfg, Kin, Dyn, DynState, Effort, Contact, QP1, QP2, Hull, State, Work)

K_INT, K_FLOAT, K_F1, K_F2, K_F3, K_I1, K_I2, K_J1, K_J2 = range(9)  # J: int32
_KINDS = {
    (np.dtype(np.float64), 1): K_F1, (np.dtype(np.float64), 2): K_F2,
    (np.dtype(np.float64), 3): K_F3, (np.dtype(np.int64), 1): K_I1,
    (np.dtype(np.int64), 2): K_I2, (np.dtype(np.int32), 1): K_J1,
    (np.dtype(np.int32), 2): K_J2,
}  # fmt: skip


def pack(groups: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The (table, ftab) of ``groups`` (one instance of each of `GROUPS`, in order)."""
    rows, floats = [], []
    for group, cls in zip(groups, GROUPS, strict=True):
        if type(group) is not cls:
            raise TypeError(f"expected a {cls.__name__}, got {type(group).__name__}")
        for name, v in zip(group._fields, group, strict=True):
            if isinstance(v, np.ndarray):
                kind = _KINDS.get((v.dtype, v.ndim))
                if kind is None or not v.flags.c_contiguous:
                    raise TypeError(f"{cls.__name__}.{name}: {v.dtype} {v.shape} not packable")
                s = list(v.shape) + [0] * (3 - v.ndim)
                rows.append([v.ctypes.data, kind, *s])
            elif isinstance(v, (bool, int, np.integer)):
                rows.append([0, K_INT, int(v), 0, 0])
            else:
                rows.append([0, K_FLOAT, len(floats), 0, 0])
                floats.append(float(v))
    return np.array(rows, dtype=np.int64), np.array(floats + [0.0], dtype=np.float64)


def _ptr_intrinsic(dtype):
    @intrinsic
    def ptr(typingctx, addr):
        sig = types.CPointer(dtype)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    return ptr


_fptr = _ptr_intrinsic(types.float64)
_iptr = _ptr_intrinsic(types.int64)
_jptr = _ptr_intrinsic(types.int32)


# copies and fills of the small arrays as plain loops: numba's slice assignment
# (``a[:] = b``) checks shapes, broadcasts and guards overlap, ~1 KB of machine code
# per site, and the sample's code is larger than the instruction cache


@njit(cache=True)
def copy1(dst, src):
    """``dst[:] = src`` for 1-d arrays of one length."""
    for j in range(dst.shape[0]):
        dst[j] = src[j]


@njit(cache=True)
def copy2(dst, src):
    """``dst[:, :] = src`` for 2-d arrays of one shape."""
    for r in range(dst.shape[0]):
        for c in range(dst.shape[1]):
            dst[r, c] = src[r, c]


@njit(cache=True)
def copy3(dst, src):
    """``dst[:, :, :] = src`` for 3-d arrays of one shape."""
    for r in range(dst.shape[0]):
        for c in range(dst.shape[1]):
            for j in range(dst.shape[2]):
                dst[r, c, j] = src[r, c, j]


@njit(cache=True)
def fill1(a, value):
    """``a[:] = value`` for a 1-d array."""
    for j in range(a.shape[0]):
        a[j] = value


@njit(cache=True)
def fill2(a, value):
    """``a[:, :] = value`` for a 2-d array."""
    for r in range(a.shape[0]):
        for c in range(a.shape[1]):
            a[r, c] = value


@njit(cache=True)
def view_f(addr, shape):
    """A float64 array of ``shape`` at address ``addr`` (owning nothing, as `borrow_f1`)."""
    return carray(_fptr(addr), shape)


@njit(cache=True)
def view_i(addr, shape):
    """An int64 array of ``shape`` at address ``addr`` (owning nothing)."""
    return carray(_iptr(addr), shape)


@njit(cache=True)
def borrow_f1(a):
    """``a`` as an array that does not own its memory (no reference count: no atomic
    increments and decrements each time compiled code passes it on); the caller keeps
    ``a`` alive while the view is used."""
    return carray(_fptr(a.ctypes.data), a.shape)


@njit(cache=True)
def borrow_f2(a):
    """`borrow_f1` of a 2-d float array."""
    return carray(_fptr(a.ctypes.data), a.shape)


@njit(cache=True)
def borrow_i1(a):
    """`borrow_f1` of a 1-d int64 array."""
    return carray(_iptr(a.ctypes.data), a.shape)


@njit(cache=True)
def borrow_i2(a):
    """`borrow_f1` of a 2-d int64 array."""
    return carray(_iptr(a.ctypes.data), a.shape)


@njit(cache=True)
def _row(t, c, kind):
    j = c[0]
    if t[j, 1] != kind:
        raise ValueError("compiled core: parameter table out of step with its layout")
    c[0] = j + 1
    return j


@njit(cache=True)
def _i(t, f, c):
    return t[_row(t, c, K_INT), 2]


@njit(cache=True)
def _f(t, f, c):
    return f[t[_row(t, c, K_FLOAT), 2]]


@njit(cache=True)
def _f1(t, f, c):
    j = _row(t, c, K_F1)
    return carray(_fptr(t[j, 0]), (t[j, 2],))


@njit(cache=True)
def _f2(t, f, c):
    j = _row(t, c, K_F2)
    return carray(_fptr(t[j, 0]), (t[j, 2], t[j, 3]))


@njit(cache=True)
def _f3(t, f, c):
    j = _row(t, c, K_F3)
    return carray(_fptr(t[j, 0]), (t[j, 2], t[j, 3], t[j, 4]))


@njit(cache=True)
def _i1(t, f, c):
    j = _row(t, c, K_I1)
    return carray(_iptr(t[j, 0]), (t[j, 2],))


@njit(cache=True)
def _i2(t, f, c):
    j = _row(t, c, K_I2)
    return carray(_iptr(t[j, 0]), (t[j, 2], t[j, 3]))


@njit(cache=True)
def _j1(t, f, c):
    j = _row(t, c, K_J1)
    return carray(_jptr(t[j, 0]), (t[j, 2],))


@njit(cache=True)
def _j2(t, f, c):
    j = _row(t, c, K_J2)
    return carray(_jptr(t[j, 0]), (t[j, 2], t[j, 3]))


@njit(cache=True)
def unpack(t, f):
    """The groups of `GROUPS` rebuilt from a table (compiled code only)."""
    c = np.zeros(1, dtype=np.int64)
    cf = Cfg(_i(t, f, c), _i(t, f, c), _i(t, f, c), _i(t, f, c), _i(t, f, c), _i(t, f, c),
             _i(t, f, c), _i(t, f, c), _i(t, f, c), _i(t, f, c), _i(t, f, c),
             _f(t, f, c), _f(t, f, c), _f(t, f, c), _f(t, f, c), _f(t, f, c), _f(t, f, c),
             _f(t, f, c), _f(t, f, c), _f(t, f, c), _f(t, f, c), _f(t, f, c), _f(t, f, c),
             _f1(t, f, c), _f1(t, f, c))  # fmt: skip
    k = Kin(_i(t, f, c), _i(t, f, c), _f1(t, f, c), _f2(t, f, c), _f2(t, f, c), _f2(t, f, c),
            _f2(t, f, c), _f2(t, f, c), _i(t, f, c), _i1(t, f, c), _i(t, f, c), _i(t, f, c),
            _f1(t, f, c), _i1(t, f, c), _i1(t, f, c), _f2(t, f, c), _f3(t, f, c),
            _i(t, f, c))  # fmt: skip
    dy = Dyn(_i(t, f, c), _i(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c),
             _f1(t, f, c), _f2(t, f, c), _f2(t, f, c), _f2(t, f, c), _f2(t, f, c),
             _f2(t, f, c), _f2(t, f, c), _i(t, f, c), _i(t, f, c), _i1(t, f, c),
             _i1(t, f, c), _f2(t, f, c), _f1(t, f, c), _f(t, f, c), _f(t, f, c),
             _f2(t, f, c), _f2(t, f, c), _f1(t, f, c), _i(t, f, c), _f1(t, f, c))  # fmt: skip
    dst = DynState(_f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c))
    e = Effort(_i(t, f, c), _f1(t, f, c), _i1(t, f, c), _f3(t, f, c), _f1(t, f, c),
               _i1(t, f, c), _i1(t, f, c), _f1(t, f, c), _i2(t, f, c), _i1(t, f, c),
               _f2(t, f, c), _f3(t, f, c), _f2(t, f, c), _f2(t, f, c),
               _f(t, f, c))  # fmt: skip
    con = Contact(_f3(t, f, c), _i1(t, f, c), _f1(t, f, c), _i1(t, f, c), _i1(t, f, c),
                  _f2(t, f, c), _i1(t, f, c))  # fmt: skip
    q1 = QP1(_i1(t, f, c), _i2(t, f, c), _i1(t, f, c), _f2(t, f, c), _f2(t, f, c),
             _f2(t, f, c), _j2(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c),
             _f1(t, f, c), _j1(t, f, c), _f2(t, f, c), _f2(t, f, c), _i1(t, f, c))  # fmt: skip
    q2 = QP2(_i1(t, f, c), _i1(t, f, c), _f2(t, f, c), _f2(t, f, c), _f2(t, f, c),
             _f2(t, f, c), _j2(t, f, c), _f2(t, f, c), _f2(t, f, c), _f2(t, f, c),
             _i1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c),
             _f1(t, f, c), _f1(t, f, c), _j1(t, f, c), _i1(t, f, c))  # fmt: skip
    h = Hull(_i1(t, f, c), _f3(t, f, c), _f2(t, f, c), _f3(t, f, c))
    s = State(_f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f2(t, f, c),
              _f1(t, f, c), _i1(t, f, c), _f1(t, f, c), _f3(t, f, c), _i1(t, f, c),
              _i1(t, f, c), _i1(t, f, c))  # fmt: skip
    w = Work(_f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f2(t, f, c),
             _f3(t, f, c), _f2(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c),
             _i1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c), _f1(t, f, c),
             _f1(t, f, c), _f1(t, f, c), _f2(t, f, c), _f2(t, f, c), _f1(t, f, c),
             _f1(t, f, c), _f2(t, f, c), _f2(t, f, c), _f1(t, f, c), _f1(t, f, c),
             _f2(t, f, c), _f1(t, f, c), _f1(t, f, c), _f2(t, f, c), _f2(t, f, c),
             _f2(t, f, c), _f2(t, f, c), _f1(t, f, c), _f1(t, f, c))  # fmt: skip
    if c[0] != t.shape[0]:
        raise ValueError("compiled core: parameter table longer than its layout")
    return cf, k, dy, dst, e, con, q1, q2, h, s, w


@njit(cache=True)
def parts(cf, k, dy, e, q1, w):
    """The `Parts` of the groups (see `DynWork`)."""
    return Parts(
        DynWork(w.qd, w.w_body, w.w_world, w.dw, w.dqd, w.v3, w.m3, w.r33, w.v4),
        EffortWork(w.leg_a, w.leg_a2, w.leg_rhs, w.leg_rhs2, w.h63, w.gram, w.vec, w.proj,
                   w.w6, w.tmp6),
        KinDyn(k.imu_on_root, k.imu_site, k.root_body),
        KinFeet(k.foot_site_ids, k.foot_body_ids, k.foot_pos_in_body, k.foot_rot_in_body,
                k.root_body),
        DynEffort(dy.m, dy.d, dy.qfrc, dy.xpos, dy.xmat, dy.site_xpos, dy.site_xmat, dy.xipos,
                  dy.root_dofadr),
        LegRows(e.leg_dofs, e.leg_n),
        QP1Rows(q1.nfeet, q1.feet, q1.p, q1.q, q1.c, q1.ce),
        QP1Check(q1.a, q1.lower, q1.upper, q1.sense, q1.p, q1.q, q1.x, q1.lam),
        CfQP1(cf.share_weight, cf.linear_factor, cf.qp1_weight),
        CfQP2(cf.fast_path, cf.n_r, cf.project, cf.qp2_exact),
    )  # fmt: skip
