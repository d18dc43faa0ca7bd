"""Backends agree on random feasible problems; failures return found=False."""

from __future__ import annotations

import numpy as np
import pytest
from estimator_biped import CORNERS

from estimator.constraints import foot_constraints
from estimator.geometry import quat_to_mat
from estimator.qp import CornerForceQP, FootWrenchQP, QuadraticProblem
from estimator.solvers import make_solver


def _unit_quat(rng, scale):
    q = np.r_[1.0, rng.normal(scale=scale, size=3)]
    return q / np.linalg.norm(q)


def _problems(rng, n=30):
    """Random QP 1 and QP 2 problems (fresh copies: builders reuse their arrays)."""
    out = []
    corners = np.stack([CORNERS, CORNERS])
    for kind in ("pyramid-cop", "cwc"):
        qp1 = FootWrenchQP(foot_constraints(CORNERS, 0.7, kind), 0.01)
        qp2 = [CornerForceQP(corners, mode, 0.01) for mode in ("weighted", "exact")]
        for _ in range(n):
            feet = np.array([[0.0, -0.1, -0.85], [0.0, 0.1, -0.85]])
            feet += rng.uniform(-0.2, 0.2, (2, 3))
            rot = np.stack([quat_to_mat(_unit_quat(rng, 0.05)) for _ in range(2)])
            force = rng.normal(scale=[80, 80, 200]) + [0, 0, 1100]
            target = np.r_[force, rng.normal(scale=30, size=3)]
            contact = [(True, True), (True, False), (False, True)][rng.integers(3)]
            out.append(_copy(qp1.build(contact, feet, rot, target)[0]))
            fz = rng.uniform(50, 900, size=2)
            cop = rng.uniform([-0.1, -0.06] * 2, [0.11, 0.06] * 2)
            for b in qp2:
                out.append(_copy(b.build((0, 1), fz, cop)))
                out.append(_copy(b.build((1,), fz, cop)))
    return out


def _copy(p: QuadraticProblem) -> QuadraticProblem:
    return QuadraticProblem(p.P.copy(), p.q.copy(), p.A.copy(), p.lower.copy(), p.upper.copy(),
                            p.sense.copy(), p.nb, p.key, p.names, p.var_names)  # fmt: skip


def test_daqp_and_persistent_osqp_agree():
    rng = np.random.default_rng(11)
    daqp, osqp = make_solver("daqp"), make_solver("osqp")
    worst = 0.0
    for p in _problems(rng):
        a, b = daqp.solve(p), osqp.solve(p)
        assert a.found and b.found
        worst = max(worst, np.abs(a.x - b.x).max())
    assert worst < 1e-3  # N (and N*m)
    assert len(osqp._probs) == 14  # one persistent OSQP per problem structure


def test_qpsolvers_backends_agree_with_daqp():
    rng = np.random.default_rng(5)
    daqp = make_solver("daqp")
    for name in ("qpsolvers:daqp", "qpsolvers:quadprog"):
        solver = make_solver(name)
        for p in _problems(rng, n=8):
            a, b = daqp.solve(p), solver.solve(p)
            assert a.found and b.found, b.status
            np.testing.assert_allclose(a.x, b.x, atol=1e-6)


@pytest.mark.parametrize("name", ["daqp", "osqp", "qpsolvers:quadprog"])
def test_infeasible_problem_returns_not_found(name):
    # x1 + x2 = -1 with x >= 0 is infeasible
    p = QuadraticProblem(
        P=np.eye(2), q=np.zeros(2), A=np.ones((1, 2)), lower=np.array([0, 0, -1.0]),
        upper=np.array([1e30, 1e30, -1.0]), sense=np.array([0, 0, 5], dtype=np.intc), nb=2,
        key=("test-infeasible",), names=("x1>=0", "x2>=0", "sum"), var_names=("x1", "x2"),
    )  # fmt: skip
    res = make_solver(name).solve(p)
    assert not res.found
    assert np.all(res.x == 0)
