"""How the compiled core's parameters and state reach compiled code in one argument.

Passing ~140 arrays to a numba function costs ~20 us per call in argument unboxing
alone (measured here), more than the whole compiled sample. So every array the core
keeps (parameters, filter state, the ``MjData`` buffers of the reference objects) is
described once in a *table*: an (N, 5) int64 array of rows ``[address, kind, s0, s1,
s2]`` (scalars: ``s0`` holds an int, or a float's bits). Compiled code
rebuilds the named tuples below from the table, field by field in declaration order
(`unpack`); each row's kind is checked, so a packing mistake raises instead of
reading the wrong memory. The Python objects owning the arrays must stay alive as long
as the table is used (``compiled.CompiledCore`` keeps them).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import carray, njit

from .core_views import _fptr, _iptr, _jptr, borrow_i2

Cfg = namedtuple("Cfg", [
    "dyn_mode", "contact_est", "orient_src", "has_dyn", "has_effort", "n_r", "n_l", "qp2_exact",
    "project", "fast_path", "paper_cop_sign", "m1", "m2", "mass", "kp", "ki", "g_norm", "gate",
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


def pack(groups: tuple) -> np.ndarray:
    """The table of ``groups`` (one instance of each of `GROUPS`, in order)."""
    rows = []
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
                bits = int(np.array(float(v)).view(np.int64))  # read back as float64
                rows.append([0, K_FLOAT, bits, 0, 0])
    return np.array(rows, dtype=np.int64)


# each group's first row in the table (the fields' order of `GROUPS`): `unpack` reads
# every row at an index known when it is compiled
_R_CFG = 0
_R_KIN = _R_CFG + len(Cfg._fields)
_R_DYN = _R_KIN + len(Kin._fields)
_R_DYNSTATE = _R_DYN + len(Dyn._fields)
_R_EFFORT = _R_DYNSTATE + len(DynState._fields)
_R_CONTACT = _R_EFFORT + len(Effort._fields)
_R_QP1 = _R_CONTACT + len(Contact._fields)
_R_QP2 = _R_QP1 + len(QP1._fields)
_R_HULL = _R_QP2 + len(QP2._fields)
_R_STATE = _R_HULL + len(Hull._fields)
_R_WORK = _R_STATE + len(State._fields)
N_ROWS = _R_WORK + len(Work._fields)  # rows of a table
CFG_M1 = _R_CFG + Cfg._fields.index("m1")  # (read by ``core_step.run1``)
KIN_NJ = _R_KIN + Kin._fields.index("joint_qposadr")  # its length: the joints


@njit(cache=True, inline="always")
def _row(t, j, kind):
    if t[j, 1] != kind:
        raise ValueError("compiled core: parameter table out of step with its layout")
    return j


@njit(cache=True, inline="always")
def _i(t, f, j):
    return t[_row(t, j, K_INT), 2]


@njit(cache=True, inline="always")
def _f(t, f, j):
    return f[_row(t, j, K_FLOAT), 2]


@njit(cache=True, inline="always")
def _f1(t, f, j):
    _row(t, j, K_F1)
    return carray(_fptr(t[j, 0]), (t[j, 2],))


@njit(cache=True, inline="always")
def _f2(t, f, j):
    _row(t, j, K_F2)
    return carray(_fptr(t[j, 0]), (t[j, 2], t[j, 3]))


@njit(cache=True, inline="always")
def _f3(t, f, j):
    _row(t, j, K_F3)
    return carray(_fptr(t[j, 0]), (t[j, 2], t[j, 3], t[j, 4]))


@njit(cache=True, inline="always")
def _i1(t, f, j):
    _row(t, j, K_I1)
    return carray(_iptr(t[j, 0]), (t[j, 2],))


@njit(cache=True, inline="always")
def _i2(t, f, j):
    _row(t, j, K_I2)
    return carray(_iptr(t[j, 0]), (t[j, 2], t[j, 3]))


@njit(cache=True, inline="always")
def _j1(t, f, j):
    _row(t, j, K_J1)
    return carray(_jptr(t[j, 0]), (t[j, 2],))


@njit(cache=True, inline="always")
def _j2(t, f, j):
    _row(t, j, K_J2)
    return carray(_jptr(t[j, 0]), (t[j, 2], t[j, 3]))


@njit(cache=True, _nrt=True)
def unpack(t):
    """The groups of `GROUPS` rebuilt from a table (compiled code only), each row read
    at its literal index and its kind checked (cheap: no counter, no allocation)."""
    t = borrow_i2(t)  # (no reference counting of the table in the accessors)
    if t.shape[0] != N_ROWS:
        raise ValueError("compiled core: parameter table out of step with its layout")
    f = carray(_fptr(t.ctypes.data), t.shape)  # the float rows' values (bits in s0)
    cf = Cfg(_i(t, f, _R_CFG + 0), _i(t, f, _R_CFG + 1), _i(t, f, _R_CFG + 2),
             _i(t, f, _R_CFG + 3), _i(t, f, _R_CFG + 4), _i(t, f, _R_CFG + 5),
             _i(t, f, _R_CFG + 6), _i(t, f, _R_CFG + 7), _i(t, f, _R_CFG + 8),
             _i(t, f, _R_CFG + 9), _i(t, f, _R_CFG + 10), _i(t, f, _R_CFG + 11),
             _i(t, f, _R_CFG + 12), _f(t, f, _R_CFG + 13), _f(t, f, _R_CFG + 14),
             _f(t, f, _R_CFG + 15), _f(t, f, _R_CFG + 16), _f(t, f, _R_CFG + 17),
             _f(t, f, _R_CFG + 18), _f(t, f, _R_CFG + 19), _f(t, f, _R_CFG + 20),
             _f(t, f, _R_CFG + 21), _f(t, f, _R_CFG + 22), _f(t, f, _R_CFG + 23),
             _f(t, f, _R_CFG + 24), _f1(t, f, _R_CFG + 25), _f1(t, f, _R_CFG + 26))  # fmt: skip
    k = Kin(_i(t, f, _R_KIN + 0), _i(t, f, _R_KIN + 1), _f1(t, f, _R_KIN + 2),
            _f2(t, f, _R_KIN + 3), _f2(t, f, _R_KIN + 4), _f2(t, f, _R_KIN + 5),
            _f2(t, f, _R_KIN + 6), _f2(t, f, _R_KIN + 7), _i(t, f, _R_KIN + 8),
            _i1(t, f, _R_KIN + 9), _i(t, f, _R_KIN + 10), _i(t, f, _R_KIN + 11),
            _f1(t, f, _R_KIN + 12), _i1(t, f, _R_KIN + 13), _i1(t, f, _R_KIN + 14),
            _f2(t, f, _R_KIN + 15), _f3(t, f, _R_KIN + 16), _i(t, f, _R_KIN + 17))  # fmt: skip
    dy = Dyn(_i(t, f, _R_DYN + 0), _i(t, f, _R_DYN + 1), _f1(t, f, _R_DYN + 2),
             _f1(t, f, _R_DYN + 3), _f1(t, f, _R_DYN + 4), _f1(t, f, _R_DYN + 5),
             _f2(t, f, _R_DYN + 6), _f2(t, f, _R_DYN + 7), _f2(t, f, _R_DYN + 8),
             _f2(t, f, _R_DYN + 9), _f2(t, f, _R_DYN + 10), _f2(t, f, _R_DYN + 11),
             _i(t, f, _R_DYN + 12), _i(t, f, _R_DYN + 13), _i1(t, f, _R_DYN + 14),
             _i1(t, f, _R_DYN + 15), _f2(t, f, _R_DYN + 16), _f1(t, f, _R_DYN + 17),
             _f(t, f, _R_DYN + 18), _f(t, f, _R_DYN + 19), _f2(t, f, _R_DYN + 20),
             _f2(t, f, _R_DYN + 21), _f1(t, f, _R_DYN + 22), _i(t, f, _R_DYN + 23),
             _f1(t, f, _R_DYN + 24))  # fmt: skip
    dst = DynState(_f1(t, f, _R_DYNSTATE + 0), _f1(t, f, _R_DYNSTATE + 1),
                   _f1(t, f, _R_DYNSTATE + 2), _f1(t, f, _R_DYNSTATE + 3),
                   _f1(t, f, _R_DYNSTATE + 4))  # fmt: skip
    e = Effort(_i(t, f, _R_EFFORT + 0), _f1(t, f, _R_EFFORT + 1), _i1(t, f, _R_EFFORT + 2),
               _f3(t, f, _R_EFFORT + 3), _f1(t, f, _R_EFFORT + 4), _i1(t, f, _R_EFFORT + 5),
               _i1(t, f, _R_EFFORT + 6), _f1(t, f, _R_EFFORT + 7), _i2(t, f, _R_EFFORT + 8),
               _i1(t, f, _R_EFFORT + 9), _f2(t, f, _R_EFFORT + 10), _f3(t, f, _R_EFFORT + 11),
               _f2(t, f, _R_EFFORT + 12), _f2(t, f, _R_EFFORT + 13), _f(t, f,
               _R_EFFORT + 14))  # fmt: skip
    con = Contact(_f3(t, f, _R_CONTACT + 0), _i1(t, f, _R_CONTACT + 1), _f1(t, f, _R_CONTACT + 2),
                  _i1(t, f, _R_CONTACT + 3), _i1(t, f, _R_CONTACT + 4), _f2(t, f, _R_CONTACT + 5),
                  _i1(t, f, _R_CONTACT + 6))  # fmt: skip
    q1 = QP1(_i1(t, f, _R_QP1 + 0), _i2(t, f, _R_QP1 + 1), _i1(t, f, _R_QP1 + 2),
             _f2(t, f, _R_QP1 + 3), _f2(t, f, _R_QP1 + 4), _f2(t, f, _R_QP1 + 5),
             _j2(t, f, _R_QP1 + 6), _f1(t, f, _R_QP1 + 7), _f1(t, f, _R_QP1 + 8),
             _f1(t, f, _R_QP1 + 9), _f1(t, f, _R_QP1 + 10), _j1(t, f, _R_QP1 + 11),
             _f2(t, f, _R_QP1 + 12), _f2(t, f, _R_QP1 + 13), _i1(t, f, _R_QP1 + 14))  # fmt: skip
    q2 = QP2(_i1(t, f, _R_QP2 + 0), _i1(t, f, _R_QP2 + 1), _f2(t, f, _R_QP2 + 2),
             _f2(t, f, _R_QP2 + 3), _f2(t, f, _R_QP2 + 4), _f2(t, f, _R_QP2 + 5),
             _j2(t, f, _R_QP2 + 6), _f2(t, f, _R_QP2 + 7), _f2(t, f, _R_QP2 + 8),
             _f2(t, f, _R_QP2 + 9), _i1(t, f, _R_QP2 + 10), _f1(t, f, _R_QP2 + 11),
             _f1(t, f, _R_QP2 + 12), _f1(t, f, _R_QP2 + 13), _f1(t, f, _R_QP2 + 14),
             _f1(t, f, _R_QP2 + 15), _f1(t, f, _R_QP2 + 16), _j1(t, f, _R_QP2 + 17),
             _i1(t, f, _R_QP2 + 18))  # fmt: skip
    h = Hull(_i1(t, f, _R_HULL + 0), _f3(t, f, _R_HULL + 1), _f2(t, f, _R_HULL + 2),
             _f3(t, f, _R_HULL + 3))  # fmt: skip
    s = State(_f1(t, f, _R_STATE + 0), _f1(t, f, _R_STATE + 1), _f1(t, f, _R_STATE + 2),
              _f1(t, f, _R_STATE + 3), _f2(t, f, _R_STATE + 4), _f1(t, f, _R_STATE + 5),
              _i1(t, f, _R_STATE + 6), _f1(t, f, _R_STATE + 7), _f3(t, f, _R_STATE + 8),
              _i1(t, f, _R_STATE + 9), _i1(t, f, _R_STATE + 10), _i1(t, f,
              _R_STATE + 11))  # fmt: skip
    w = Work(_f1(t, f, _R_WORK + 0), _f1(t, f, _R_WORK + 1), _f1(t, f, _R_WORK + 2),
             _f1(t, f, _R_WORK + 3), _f2(t, f, _R_WORK + 4), _f3(t, f, _R_WORK + 5),
             _f2(t, f, _R_WORK + 6), _f1(t, f, _R_WORK + 7), _f1(t, f, _R_WORK + 8),
             _f1(t, f, _R_WORK + 9), _i1(t, f, _R_WORK + 10), _f1(t, f, _R_WORK + 11),
             _f1(t, f, _R_WORK + 12), _f1(t, f, _R_WORK + 13), _f1(t, f, _R_WORK + 14),
             _f1(t, f, _R_WORK + 15), _f1(t, f, _R_WORK + 16), _f2(t, f, _R_WORK + 17),
             _f2(t, f, _R_WORK + 18), _f1(t, f, _R_WORK + 19), _f1(t, f, _R_WORK + 20),
             _f2(t, f, _R_WORK + 21), _f2(t, f, _R_WORK + 22), _f1(t, f, _R_WORK + 23),
             _f1(t, f, _R_WORK + 24), _f2(t, f, _R_WORK + 25), _f1(t, f, _R_WORK + 26),
             _f1(t, f, _R_WORK + 27), _f2(t, f, _R_WORK + 28), _f2(t, f, _R_WORK + 29),
             _f2(t, f, _R_WORK + 30), _f2(t, f, _R_WORK + 31), _f1(t, f, _R_WORK + 32),
             _f1(t, f, _R_WORK + 33))  # fmt: skip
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
