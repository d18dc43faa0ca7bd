"""Analytic static cases: the truth is statics, not a copy of an earlier output."""

from __future__ import annotations

import numpy as np
import pytest
from estimator_biped import CORNERS
from estimator_static import MASS, G, run_static

from estimator import EstimatorWarning

H = -0.9  # feet 0.9 m below the CoM
SYM = np.array([[0.0, -0.1, H], [0.0, 0.1, H]])
MG = MASS * G


@pytest.mark.parametrize("mode", ["weighted", "scaled", "exact"])
def test_symmetric_double_stance_splits_equally(mode):
    e = run_static(SYM, [True, True], qp2_mode=mode)
    assert e.found and e.reason == "ok"
    fz = e.force_in_foot[:, 2]
    assert fz[0] == pytest.approx(fz[1], rel=1e-9)
    assert fz.sum() == pytest.approx(MG, rel=0.02)  # W = 0.01 shrinks a little
    np.testing.assert_allclose(e.corner_forces[:4], e.corner_forces[4:], rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(e.cop_in_foot, 0.0, atol=1e-9)


@pytest.mark.parametrize("corner", range(4))
def test_com_above_one_corner_loads_that_corner_alone(corner):
    x, y = CORNERS[corner]
    feet = np.array([[-x, -y, H], [0.3, 0.3, H]])
    e = run_static(feet, [True, False], qp1_weight=1e-9, qp2_mode="exact")
    assert e.found
    np.testing.assert_allclose(e.cop_in_foot[:2], [x, y], atol=1e-6)
    expected = np.zeros(8)
    expected[corner] = MG
    np.testing.assert_allclose(e.corner_forces, expected, atol=1e-3)


def test_single_support_gives_exactly_zero_on_swing_foot():
    for contact, swing in (([True, False], 1), ([False, True], 0)):
        feet = np.array([[0.02, -0.1, H], [0.0, 0.1, H]])
        feet[swing, 2] += 0.05  # the swing foot 5 cm up
        e = run_static(feet, contact, acc_world=(0.5, -0.3, 0.2))
        assert e.found
        assert np.all(e.force_in_world[swing] == 0.0)
        assert np.all(e.moment_in_world[swing] == 0.0)
        assert np.all(e.corner_forces[4 * swing : 4 * swing + 4] == 0.0)
        assert np.all(e.cop_in_foot[2 * swing : 2 * swing + 2] == 0.0)
        assert e.force_in_foot[1 - swing, 2] > 0.9 * MASS * (G + 0.2)


def test_swing_as_equalities_gives_the_same_answer():
    feet = np.array([[0.02, -0.1, H], [0.0, 0.1, H]])
    a = run_static(feet, [True, False], acc_world=(0.5, 0, 0))
    b = run_static(feet, [True, False], acc_world=(0.5, 0, 0), swing_as_equalities=True)
    np.testing.assert_allclose(a.corner_forces, b.corner_forces, atol=1e-6)
    np.testing.assert_allclose(a.force_in_world, b.force_in_world, atol=1e-6)


def test_qp1_total_force_is_m_times_c_ddot_minus_g():
    acc = np.array([0.4, -0.2, 0.3])  # inside the friction pyramid
    feet = np.array([[0.01, -0.1, H], [-0.02, 0.1, H]])
    expected = MASS * (acc - np.array([0, 0, -G]))
    e = run_static(feet, [True, True], acc_world=acc, qp1_weight=1e-8)
    np.testing.assert_allclose(e.force_in_world.sum(axis=0), expected, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(e.target_wrench[:3], expected, rtol=1e-12)
    # the paper's W = 0.01 I pulls the total low, by less than 2% here
    p = run_static(feet, [True, True], acc_world=acc)
    assert 0.98 * expected[2] < p.force_in_world.sum(axis=0)[2] < expected[2]


def test_literal_cost_halves_forces():
    feet = np.array([[0.01, -0.1, H], [-0.02, 0.1, H]])
    right = run_static(feet, [True, True], acc_world=(0.3, 0, 0))
    literal = run_static(feet, [True, True], acc_world=(0.3, 0, 0), literal_cost=True)
    # the constraints are cones, so halving q halves the optimum exactly
    np.testing.assert_allclose(literal.force_in_world, 0.5 * right.force_in_world, rtol=1e-6)
    np.testing.assert_allclose(literal.corner_forces, 0.5 * right.corner_forces, rtol=1e-5)


def test_paper_cop_sign_mirrors_the_cop():
    feet = np.array([[-0.05, -0.03, H], [0.3, 0.3, H]])  # CoM above (0.05, 0.03)
    ok = run_static(feet, [True, False], qp1_weight=1e-9)
    flipped = run_static(feet, [True, False], qp1_weight=1e-9, paper_cop_sign=True)
    np.testing.assert_allclose(ok.cop_in_foot[:2], [0.05, 0.03], atol=1e-6)
    np.testing.assert_allclose(flipped.cop_in_foot[:2], [-0.05, -0.03], atol=1e-6)


def test_symmetric_box_lets_the_cop_leave_the_contact_hull():
    feet = np.array([[0.114, 0.0, H], [0.3, 0.3, H]])  # CoM above x = -0.114 (heel at -0.110)
    hull = run_static(feet, [True, False], qp1_weight=1e-9, qp2_mode="exact")
    assert hull.found and hull.cop_in_foot[0] == pytest.approx(-0.110, abs=1e-7)
    box = run_static(feet, [True, False], qp1_weight=1e-9, qp2_mode="exact",
                     symmetric_cop_box=True)  # fmt: skip
    assert box.found and box.cop_in_foot[0] == pytest.approx(-0.114, abs=1e-6)  # outside
    with pytest.warns(EstimatorWarning, match="QP 2 failed"):
        raw = run_static(feet, [True, False], qp1_weight=1e-9, qp2_mode="exact",
                         symmetric_cop_box=True, project_cop_into_hull=False)  # fmt: skip
    assert not raw.found and "QP 2" in raw.reason  # (9) literally makes QP 2 infeasible


def test_weighted_qp2_biases_the_cop_and_exact_does_not():
    feet = np.array([[-0.08, -0.04, H], [0.3, 0.3, H]])  # CoP (0.08, 0.04)
    cop_err = {}
    for mode in ("weighted", "scaled", "exact"):
        e = run_static(feet, [True, False], qp1_weight=1e-9, qp2_mode=mode)
        f = e.corner_forces[:4]
        cop_of_corners = (f @ CORNERS) / f.sum()
        cop_err[mode] = np.linalg.norm(cop_of_corners - e.cop_in_foot[:2])
    assert cop_err["weighted"] > 5e-3  # paper-notes item 7: mm-level bias
    assert cop_err["scaled"] < 0.2 * cop_err["weighted"]
    assert cop_err["exact"] < 1e-7


def test_flight_phase_is_defined():
    e = run_static(SYM, [False, False], acc_world=(0, 0, -G))
    assert e.found and e.reason == "flight"
    assert np.all(e.corner_forces == 0.0) and np.all(e.force_in_world == 0.0)


def test_contact_flagged_in_free_fall_is_flight():
    """Both feet flagged, the accelerometer reads 0: QP 1 leaves both unloaded: flight."""
    e = run_static(SYM, [True, True], acc_world=(0, 0, -G))
    assert e.found and e.reason == "flight"
    assert np.all(np.abs(e.force_in_world) < 1e-6) and np.all(np.abs(e.corner_forces) < 1e-6)
    assert np.all(np.isfinite(e.cop_in_foot))


def test_pseudo_inverse_baseline_reports_violations():
    feet = np.array([[-0.25, -0.0, H], [0.3, 0.3, H]])  # CoM 0.25 m ahead of the ankle
    pinv = run_static(feet, [True, False], qp1_weight=1e-9, method="pinv")
    qp = run_static(feet, [True, False], qp1_weight=1e-9)
    assert pinv.cop_in_foot[0] == pytest.approx(0.25, abs=1e-6)
    assert "R.cop_in_hull" in pinv.violated_constraints
    assert any(v.startswith("R.corner") for v in pinv.violated_constraints)
    assert pinv.corner_forces[:4].min() < 0
    assert qp.violated_constraints == () and qp.corner_forces.min() >= -1e-9
    assert qp.cop_in_foot[0] == pytest.approx(0.122, abs=1e-6)  # clamped to the toe
