"""The env step's per-substep loop and elementwise sensor arithmetic, compiled.

An env step is ``control_substeps`` (10) calls of MuJoCo's ``mj_step`` (~15 us each)
and, in Python, the per-substep copies around them (servo targets into
``MjData.ctrl``, ``sensordata`` into the step's rows, the push into
``xfrc_applied``) plus the checks and arithmetic of the step's sensor models: ~2-3 us
of interpreter and numpy call overhead per operation, on arrays of 10 x 12 values.
Here those loops are compiled with numba (cached on disk, ``cache=True``):

- `run_substeps` calls the C function ``mj_step`` on the model's and data's
  addresses (libmujoco loaded into numba's JIT symbol table, resolved by name, so
  the on-disk cache holds no address), the same function ``mujoco.mj_step`` runs,
  with the same inputs: the physics is bit for bit that of the Python loop
  (`substeps_python`, the readable definition, which runs without numba);
- `effort_reading` is `sensors.EffortSensor`'s expression after its ``tanh`` (which
  numpy computes), operation by operation in numpy's order, so every reading is
  bit-identical (IEEE arithmetic, no fused multiply-add: numba's default).

One difference of kind: the Python bindings turn a MuJoCo *error* (``mju_error``:
not a warning, e.g. an out-of-memory arena, which this fixed-size model does not
reach) into a ``mujoco.FatalError``; called from compiled code MuJoCo's default
handler ends the process. Diverged states are warnings (``mjWARN_BADQACC``...) and
are handled by the env as before.
"""

from __future__ import annotations

import functools
import os

import mujoco
import numpy as np

try:
    import llvmlite.binding as _llvm
    from numba import njit, types
except ImportError:  # pragma: no cover - numba is a dependency; the Python loops run
    njit = types = _llvm = None


@functools.cache
def available() -> bool:
    """True if numba imported and libmujoco is loaded into its JIT's symbol table."""
    if _llvm is None:
        return False
    mj_dir = os.path.dirname(mujoco.__file__)
    libs = sorted(f for f in os.listdir(mj_dir) if f.startswith("libmujoco.so"))
    libs += sorted(f for f in os.listdir(mj_dir) if f.startswith("libmujoco") and
                   f.endswith(".dylib"))  # fmt: skip
    if not libs:
        return False
    _llvm.load_library_permanently(os.path.join(mj_dir, libs[0]))
    return True


def substeps_python(model, data, targets, push, has_push, trunk, rows) -> None:
    """The substep loop in Python: per substep i, the push ``push[i]`` (N, world) on
    the trunk if ``has_push``, ``ctrl = targets[i]``, one ``mj_step``, then
    ``rows[i] = sensordata``."""
    ctrl, sensordata, mj_step = data.ctrl, data.sensordata, mujoco.mj_step
    if has_push:
        for i in range(targets.shape[0]):
            data.xfrc_applied[trunk, :3] = push[i]
            ctrl[:] = targets[i]
            mj_step(model, data)
            rows[i] = sensordata
    else:
        for i in range(targets.shape[0]):
            ctrl[:] = targets[i]
            mj_step(model, data)
            rows[i] = sensordata


if types is not None:
    _mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))

    @njit(cache=True)
    def _substeps(m, d, targets, push, has_push, trunk, ctrl, sensordata, xfrc, rows):
        for i in range(targets.shape[0]):
            if has_push:
                for j in range(3):
                    xfrc[trunk, j] = push[i, j]
            for j in range(ctrl.shape[0]):
                ctrl[j] = targets[i, j]
            _mj_step(m, d)
            for j in range(sensordata.shape[0]):
                rows[i, j] = sensordata[j]

    @njit(cache=True)
    def _finite(a, b):
        for x in a.ravel():
            if not np.isfinite(x):
                return False
        for x in b:  # noqa: SIM110  (a loop numba compiles; all() of a generator it does not)
            if not np.isfinite(x):
                return False
        return True

    @njit(cache=True)
    def _effort(t, tau, qd, gain, noise, has_noise, coulomb, viscous, quantum, out):
        n, k = t.shape
        for i in range(n):
            for j in range(k):
                r = t[i, j] * coulomb
                r = r + tau[i, j]
                r = r + viscous * qd[i, j]
                r = r * gain[j]
                if has_noise:
                    r = r + noise[i, j]
                if quantum > 0:
                    r = np.rint(r / quantum) * quantum
                out[i, j] = r


def run_substeps(model, data, targets, push, has_push: bool, trunk: int) -> np.ndarray:
    """Step ``model``/``data`` once per row of ``targets`` (n, nu) [rad servo targets];
    with ``has_push``, ``push[i]`` (n, 3) [N, world] on body ``trunk`` during substep
    i. Returns the rows (n, nsensordata) of ``sensordata`` after each step."""
    rows = np.empty((targets.shape[0], model.nsensordata))
    if available():
        _substeps(model._address, data._address, targets, push, has_push, trunk, data.ctrl,
                  data.sensordata, data.xfrc_applied, rows)  # fmt: skip
    else:  # pragma: no cover - without numba
        substeps_python(model, data, targets, push, has_push, trunk, rows)
    return rows


def all_finite(rows: np.ndarray, qpos: np.ndarray) -> bool:
    """True if every value of ``rows`` (n, m) and ``qpos`` (nq,) is finite."""
    if njit is None:  # pragma: no cover
        return bool(np.isfinite(qpos).all() and np.isfinite(rows).all())
    return _finite(rows, qpos)


def effort_reading(tanh_term, tau, qd, gain, noise, coulomb, viscous, quantum) -> np.ndarray:
    """``gain * ((tanh_term * coulomb + tau) + viscous * qd) (+ noise)``, quantised to
    ``quantum`` (if > 0) as ``rint(x / quantum) * quantum``, elementwise in that order;
    arrays (n, 12), ``gain`` (12,), ``noise`` (n, 12) or None. See `EffortSensor`."""
    if njit is None:  # pragma: no cover
        r = tanh_term * coulomb
        r += tau
        r += viscous * qd
        r *= gain
        if noise is not None:
            r += noise
        if quantum > 0:
            r /= quantum
            np.rint(r, out=r)
            r *= quantum
        return r
    out = np.empty_like(tau)
    has_noise = noise is not None
    _effort(tanh_term, tau, qd, gain, noise if has_noise else tau, has_noise, float(coulomb),
            float(viscous), float(quantum), out)  # fmt: skip
    return out
