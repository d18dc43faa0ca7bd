"""QP backends. Each takes a :class:`~estimator.qp.QuadraticProblem`, returns a
:class:`QPResult`, and never raises on a failed solve (``found=False`` instead).

Backends (``make_solver(name)``):
  * ``"daqp"`` (default): DAQP's dual active-set solver, exact, called directly on
    the problem arrays (which are already in DAQP's form). This is the backend
    qpsolvers uses for ``solver="daqp"``, minus qpsolvers' per-call conversion
    overhead (measured: ~2x the solver call itself).
  * ``"osqp"``: persistent OSQP: ``osqp.OSQP`` set up once per problem structure
    (dense sparsity pattern, explicit zeros kept), then ``update(q, l, u, Px, Ax)`` and
    the solver's own warm start; ``eps_abs = eps_rel = 1e-9`` and polishing.
  * ``"qpsolvers:<name>"``: any qpsolvers backend (``daqp``, ``quadprog``, ``osqp``, ...)
    through ``qpsolvers.solve_problem``, rebuilding the problem every call.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .errors import ConfigError
from .qp import EQ, INF, QuadraticProblem


@dataclass
class QPResult:
    """Outcome of one solve.

    Attributes:
        x: (n,) solution (zeros if not found).
        found: True if the solver reports an optimal solution.
        status: backend status text.
        active: (nb+m,) bool, inequality bounds/rows active at the solution (in the
            order of ``problem.names``; equalities are never flagged).
        solve_time_us: wall time of the call [us].
    """

    x: np.ndarray
    found: bool
    status: str
    active: np.ndarray
    solve_time_us: float


class QPSolver(Protocol):
    name: str

    def solve(self, problem: QuadraticProblem) -> QPResult: ...


def _fail(problem: QuadraticProblem, status: str, t0: float) -> QPResult:
    n, m = problem.q.shape[0], problem.A.shape[0]
    return QPResult(
        np.zeros(n), False, status, np.zeros(problem.nb + m, dtype=bool),
        (time.perf_counter() - t0) * 1e6,
    )  # fmt: skip


class DaqpSolver:
    """DAQP called directly on the problem's arrays (no conversion; DAQP's own form).

    ``daqp.solve`` is used rather than a persistent ``daqp.Model``: measured here, its
    set-up is cheaper than ``Model.update`` for these tiny dense problems, and the
    active-set solve itself takes ~1 us.
    """

    name = "daqp"

    def __init__(self, **settings: float) -> None:
        import daqp

        self._solve = daqp.solve
        self.settings = dict(settings)

    def solve(self, problem: QuadraticProblem) -> QPResult:
        t0 = time.perf_counter()
        p = problem
        try:
            x, _, exitflag, info = self._solve(
                p.P, p.q, p.A, p.upper, p.lower, p.sense, **self.settings
            )
        except Exception as exc:  # noqa: BLE001 - a solver must never crash a rollout
            return _fail(p, f"daqp error: {exc}", t0)
        if exitflag <= 0:
            return _fail(p, f"daqp exitflag {exitflag}", t0)
        active = np.logical_and(info["lam"] != 0.0, p.sense != EQ)
        return QPResult(x, True, "optimal", active, (time.perf_counter() - t0) * 1e6)


class OsqpSolver:
    """Persistent OSQP problems keyed on ``problem.key`` (see module docstring).

    Args:
        eps_abs, eps_rel: OSQP tolerances. polishing: OSQP solution polishing.
        max_iter: iteration limit. active_tol: |dual| above which a row counts active.
        quiet: silence OSQP 1.1's C-level "Polishing not needed" line, which it prints
            even with ``verbose=False``, by pointing file descriptor 1 at /dev/null for
            the call (a few microseconds; output of other threads meanwhile is lost).
    """

    name = "osqp"

    def __init__(self, eps_abs: float = 1e-9, eps_rel: float = 1e-9, polishing: bool = True,
                 max_iter: int = 20000, active_tol: float = 1e-7,
                 quiet: bool = True) -> None:  # fmt: skip
        import osqp
        import scipy.sparse as sp

        self._osqp, self._sp = osqp, sp
        self.settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, polishing=polishing,
                             max_iter=max_iter, verbose=False)  # fmt: skip
        self.active_tol = active_tol
        self.quiet = quiet
        self._probs: dict[tuple, tuple] = {}

    def _setup(self, p: QuadraticProblem) -> tuple:
        n, m, nb = p.q.shape[0], p.A.shape[0], p.nb
        a_full = np.zeros((nb + m, n))
        a_full[:nb] = np.eye(n)[:nb]
        a_full[nb:] = p.A
        iu, ju = np.triu_indices(n)
        order = np.lexsort((iu, ju))  # CSC (column-major) order of the upper triangle
        iu, ju = iu[order], ju[order]
        ia, ja = np.nonzero(np.ones((nb + m, n)).T)  # column-major dense pattern
        ja, ia = ia, ja
        # dense patterns: entries that are 0 now may not be later
        pm = self._sp.csc_matrix((np.ones(len(iu)), (iu, ju)), shape=(n, n))
        pm.sort_indices()
        pm.data[:] = p.P[iu, ju]
        am = self._sp.csc_matrix((np.ones(len(ia)), (ia, ja)), shape=(nb + m, n))
        am.sort_indices()
        am.data[:] = a_full[ia, ja]
        solver = self._osqp.OSQP()
        solver.setup(pm, p.q, am, p.lower, p.upper, **self.settings)
        entry = (solver, (iu, ju), a_full, (ia, ja))
        self._probs[p.key] = entry
        return entry

    def solve(self, problem: QuadraticProblem) -> QPResult:
        t0 = time.perf_counter()
        p = problem
        entry = self._probs.get(p.key)
        try:
            if entry is None:
                entry = self._setup(p)
            else:
                solver, (iu, ju), a_full, (ia, ja) = entry
                a_full[p.nb :] = p.A
                solver.update(q=p.q, l=p.lower, u=p.upper, Px=p.P[iu, ju], Ax=a_full[ia, ja])
            solve = entry[0].solve
            res = _silenced(solve) if self.quiet else solve(raise_error=False)
        except Exception as exc:  # noqa: BLE001 - a solver must never crash a rollout
            self._probs.pop(p.key, None)
            return _fail(p, f"osqp error: {exc}", t0)
        if res.info.status_val not in (1, 2):  # solved, solved inaccurate
            return _fail(p, f"osqp status {res.info.status}", t0)
        active = (np.abs(res.y) > self.active_tol) & (p.sense != EQ)
        return QPResult(np.array(res.x), True, res.info.status, active,
                        (time.perf_counter() - t0) * 1e6)  # fmt: skip


class QpsolversSolver:
    """Any qpsolvers backend via ``qpsolvers.solve_problem`` (rebuilt every call)."""

    def __init__(self, backend: str, **settings: float) -> None:
        import qpsolvers

        if backend not in qpsolvers.available_solvers:
            raise ConfigError(
                f"qpsolvers backend {backend!r} unavailable; have {qpsolvers.available_solvers}"
            )
        self._qps, self.backend, self.settings = qpsolvers, backend, settings
        self.name = f"qpsolvers:{backend}"

    def solve(self, problem: QuadraticProblem) -> QPResult:
        t0 = time.perf_counter()
        p, nb = problem, problem.nb
        n = p.q.shape[0]
        lo, up, eq = p.lower[nb:], p.upper[nb:], p.sense[nb:] == EQ
        iu = np.flatnonzero(~eq & (up < INF))
        il = np.flatnonzero(~eq & (lo > -INF))
        g = np.vstack([p.A[iu], -p.A[il]])
        h = np.concatenate([up[iu], -lo[il]])
        lb = ub = None
        if nb:
            lb = np.where(p.lower[:nb] > -INF, p.lower[:nb], -np.inf)
            ub = np.where(p.upper[:nb] < INF, p.upper[:nb], np.inf)
        qp = self._qps.Problem(
            p.P, p.q, g if len(h) else None, h if len(h) else None,
            p.A[eq] if eq.any() else None, lo[eq] if eq.any() else None, lb, ub,
        )  # fmt: skip
        try:
            sol = self._qps.solve_problem(qp, solver=self.backend, **self.settings)
        except Exception as exc:  # noqa: BLE001 - a solver must never crash a rollout
            return _fail(p, f"{self.name} error: {exc}", t0)
        if not sol.found or sol.x is None or not np.isfinite(sol.x).all():
            return _fail(p, f"{self.name} found no solution", t0)
        active = np.zeros(nb + p.A.shape[0], dtype=bool)
        if sol.z is not None and len(h):
            z = np.abs(np.asarray(sol.z)) > 1e-9
            active[nb + iu] |= z[: len(iu)]
            active[nb + il] |= z[len(iu) :]
        if nb and sol.z_box is not None:
            active[:nb] = np.abs(np.asarray(sol.z_box)[:n]) > 1e-9
        return QPResult(np.array(sol.x), True, "optimal", active,
                        (time.perf_counter() - t0) * 1e6)  # fmt: skip


_DEVNULL: int | None = None


def _silenced(solve):
    """Run ``solve(raise_error=False)`` with the process's fd 1 sent to /dev/null."""
    global _DEVNULL
    if _DEVNULL is None:
        _DEVNULL = os.open(os.devnull, os.O_WRONLY)
    saved = os.dup(1)
    try:
        os.dup2(_DEVNULL, 1)
        return solve(raise_error=False)
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def make_solver(name: str) -> QPSolver:
    """Backend by name: ``"daqp"``, ``"osqp"``, or ``"qpsolvers:<backend>"``."""
    if name == "daqp":
        return DaqpSolver()
    if name == "osqp":
        return OsqpSolver()
    if name.startswith("qpsolvers:"):
        return QpsolversSolver(name.split(":", 1)[1])
    raise ConfigError(f"unknown solver {name!r}; expected 'daqp', 'osqp' or 'qpsolvers:<name>'")
