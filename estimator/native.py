"""C entry points of MuJoCo and DAQP, callable from numba-compiled code.

The compiled estimator core (``core_*.py``) calls MuJoCo's
``mj_kinematics``, ``mj_comPos``, ``mj_inverse``, ... on the addresses of the Python
``MjModel``/``MjData`` objects, and DAQP's ``daqp_quadprog`` (the solver of record, the
same C function the ``daqp`` Python module runs) on the QP arrays. Both libraries'
symbols are made visible to numba's JIT linker with ``load_library_permanently``;
the functions are declared as numba ``ExternalFunction`` s, resolved by name when the
code is compiled or loaded from numba's on-disk cache (so the cache stays valid
across processes: no address is baked into the compiled code).

Pointers travel as ``intp`` (x86-64 and aarch64 pass pointers and 64-bit integers in
the same registers). DAQP's problem and result structs are written into int64/int32
views of one buffer with the layout of DAQP >= 0.6 (``DAQPProblem``: n, m, ms, then
the H, f, A, bupper, blower, sense pointers; ``DAQPResult``: x, lam, fval, soft_slack,
exitflag). `daqp_layout_ok` checks that layout against the ``daqp`` module on small
problems once per process; the compiled core is refused (the Python path runs)
if it fails.
"""

from __future__ import annotations

import functools
import glob
import hashlib
import os

import numpy as np

try:
    import llvmlite.binding as _llvm
    from numba import njit, types
except ImportError:  # pragma: no cover - numba is a dependency; keep import errors clear
    njit = types = _llvm = None

_LOADED = False


def available() -> bool:
    """True if numba imported and both C libraries were loaded for the JIT."""
    return load_libraries()


_CORE_MODULES = (
    "native", "core_views", "core_layout", "core_kernels", "core_effort", "core_contact", "core_qp",
    "core_io", "core_step",
)  # fmt: skip


def clear_stale_cache() -> None:
    """Delete numba's cached core if any of its source files changed.

    numba keys each cached function on its own file's time stamp only, so a function
    calling into a changed module of the core would load stale machine code. One hash
    of all the core's sources, kept beside the cache, catches that."""
    here = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for m in _CORE_MODULES:
        with open(os.path.join(here, m + ".py"), "rb") as f:
            h.update(f.read())
    digest = h.hexdigest()
    from numba import config

    dirs = [os.path.join(here, "__pycache__")]
    if config.CACHE_DIR:
        dirs += [d for d, _, _ in os.walk(config.CACHE_DIR) if d.endswith("estimator")]
    for d in dirs:
        stamp = os.path.join(d, "compiled_core.sha256")
        try:
            with open(stamp) as f:
                if f.read().strip() == digest:
                    continue
        except OSError:
            pass
        try:
            for m in _CORE_MODULES:
                for path in glob.glob(os.path.join(d, f"{m}.*.nb[ic]")):
                    os.remove(path)
            os.makedirs(d, exist_ok=True)
            with open(stamp, "w") as f:
                f.write(digest)
        except OSError:  # a read-only install: numba caches elsewhere
            continue


@functools.cache
def load_libraries() -> bool:
    """Load libmujoco and DAQP's extension module into the JIT's symbol table (and
    drop a stale on-disk cache first, `clear_stale_cache`)."""
    global _LOADED
    if _llvm is None:
        return False
    clear_stale_cache()
    import daqp
    import mujoco

    mj_dir = os.path.dirname(mujoco.__file__)
    libs = [f for f in os.listdir(mj_dir) if f.startswith("libmujoco.so")]
    libs += [f for f in os.listdir(mj_dir) if f.startswith("libmujoco") and f.endswith(".dylib")]
    if not libs:
        return False
    _llvm.load_library_permanently(os.path.join(mj_dir, sorted(libs)[0]))
    _llvm.load_library_permanently(daqp.__file__)
    _LOADED = True
    return True


if types is not None:
    _p, _i, _v = types.intp, types.int32, types.void
    mj_kinematics = types.ExternalFunction("mj_kinematics", _v(_p, _p))
    mj_comPos = types.ExternalFunction("mj_comPos", _v(_p, _p))
    mj_comVel = types.ExternalFunction("mj_comVel", _v(_p, _p))
    mj_inverse = types.ExternalFunction("mj_inverse", _v(_p, _p))
    mj_rne = types.ExternalFunction("mj_rne", _v(_p, _p, _i, _p))
    mj_rnePostConstraint = types.ExternalFunction("mj_rnePostConstraint", _v(_p, _p))
    mj_jacSite = types.ExternalFunction("mj_jacSite", _v(_p, _p, _p, _p, _i))
    mj_jac = types.ExternalFunction("mj_jac", _v(_p, _p, _p, _p, _p, _i))
    mj_objectAcceleration = types.ExternalFunction(
        "mj_objectAcceleration", _v(_p, _p, _i, _i, _p, _i)
    )
    mju_mulQuat = types.ExternalFunction("mju_mulQuat", _v(_p, _p, _p))
    mju_negQuat = types.ExternalFunction("mju_negQuat", _v(_p, _p))
    mju_mat2Quat = types.ExternalFunction("mju_mat2Quat", _v(_p, _p))
    mju_quat2Mat = types.ExternalFunction("mju_quat2Mat", _v(_p, _p))
    mju_rotVecQuat = types.ExternalFunction("mju_rotVecQuat", _v(_p, _p, _p))
    daqp_quadprog = types.ExternalFunction("daqp_quadprog", _v(_p, _p, _p))

    @njit(cache=True)
    def daqp_solve(buf, h, f, a, upper, lower, sense, work_sense, x, lam, n, m, ms):
        """Solve ``min 1/2 x'Hx + f'x`` s.t. ``lower <= [x[:ms]; A x] <= upper`` with
        DAQP's C ``daqp_quadprog`` (default settings, as ``daqp.solve``).

        ``buf`` (32,) int64 holds the problem and result structs; ``work_sense`` (m,)
        int32 receives a copy of ``sense`` (DAQP marks its working set in it). Writes
        ``x`` (n,) and ``lam`` (m,); returns (exitflag, solve+setup time [s])."""
        b32 = buf.view(np.int32)
        bf = buf.view(np.float64)
        for j in range(m):
            work_sense[j] = sense[j]
        for j in range(32):
            buf[j] = 0
        b32[0], b32[1], b32[2] = n, m, ms  # DAQPProblem at buf[0:16]
        buf[2], buf[3], buf[4] = h.ctypes.data, f.ctypes.data, a.ctypes.data
        buf[5], buf[6], buf[7] = upper.ctypes.data, lower.ctypes.data, work_sense.ctypes.data
        buf[16], buf[17] = x.ctypes.data, lam.ctypes.data  # DAQPResult at buf[16:32]
        daqp_quadprog(buf.ctypes.data + 128, buf.ctypes.data, 0)
        return int(b32[40]), bf[22] + bf[23]


@functools.cache
def daqp_layout_ok() -> bool:
    """True if `daqp_solve` agrees with ``daqp.solve`` (bit for bit, exit flags and
    multipliers too) on a fixed set of small random QPs with bounds and equalities."""
    if not load_libraries():
        return False
    import daqp

    rng = np.random.default_rng(12)
    buf = np.zeros(32, dtype=np.int64)
    for trial in range(24):
        n, ma = 4 + trial % 5, 3 + trial % 7
        nb = n if trial % 2 else 0
        g = rng.normal(size=(n, n))
        h = g @ g.T + 0.1 * np.eye(n)
        f, a = rng.normal(size=n), rng.normal(size=(ma, n))
        upper = np.concatenate([np.full(nb, 1e30), rng.normal(size=ma)])
        lower = np.concatenate([np.zeros(nb), np.full(ma, -1e30)])
        sense = np.zeros(nb + ma, dtype=np.int32)
        if trial % 3 == 0:
            sense[-1], lower[-1] = 5, upper[-1]
        x, lam, ws = np.zeros(n), np.zeros(nb + ma), np.zeros(nb + ma, dtype=np.int32)
        flag, _ = daqp_solve(buf, h, f, a, upper, lower, sense, ws, x, lam, n, nb + ma, nb)
        xr, _, flag_r, info = daqp.solve(h, f, a, upper, lower, sense.astype(np.intc))
        if flag != flag_r:
            return False
        if flag_r > 0 and not (np.array_equal(x, xr) and np.array_equal(lam, info["lam"])):
            return False
    return True


def rne_matches_inverse(model, trials: int = 3) -> bool:
    """True if ``mj_rne`` (with accelerations) plus ``armature * qacc`` gives
    ``mj_inverse``'s ``qfrc_inverse`` on ``model`` (to 1e-9 relative) at random states:
    no passive forces, no constraint forces, nothing else in it."""
    import mujoco

    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    out = np.zeros(model.nv)
    for _ in range(trials):
        data.qpos[:] = model.qpos0
        mujoco.mj_integratePos(model, data.qpos, rng.normal(size=model.nv) * 0.3, 1.0)
        data.qvel[:] = rng.normal(size=model.nv)
        data.qacc[:] = rng.normal(size=model.nv) * 10.0
        mujoco.mj_inverse(model, data)
        ref = data.qfrc_inverse.copy()
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_rne(model, data, 1, out)
        out += model.dof_armature * data.qacc
        if not np.allclose(out, ref, rtol=0, atol=1e-9 * (1.0 + np.abs(ref).max())):
            return False
    return True
