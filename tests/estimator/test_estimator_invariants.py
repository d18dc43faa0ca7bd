"""Every solution satisfies the physics: f >= 0, CoP in the contact hull, friction,
and (for the wrench-cone variant) the cone built from the corners' friction pyramids."""

from __future__ import annotations

import numpy as np
import pytest
from estimator_biped import CORNERS
from estimator_static import G, run_static, static_robot
from scipy.optimize import linprog

from estimator import ContactForceEstimator, EstimatorConfig
from estimator.constraints import contact_wrench_cone
from estimator.geometry import quat_to_mat

MU = 0.6
TOL = 1e-6


def _random_case(rng):
    feet = np.array([[0.0, -0.1, -0.85], [0.0, 0.1, -0.85]])
    feet[:, :2] += rng.uniform(-0.2, 0.2, size=(2, 2))
    axes = rng.normal(size=(2, 3))
    angles = rng.uniform(0, 0.15, size=2)  # tilted feet, up to ~9 deg
    rot = np.stack([_axis_angle(a, t) for a, t in zip(axes, angles, strict=True)])
    acc = rng.normal(scale=[2.0, 2.0, 1.5])
    contact = [(True, True), (True, False), (False, True)][rng.integers(3)]
    return feet, rot, acc, contact


def _axis_angle(axis, angle):
    axis = axis / np.linalg.norm(axis)
    return quat_to_mat(np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis])


def _check(e, contact, cone):
    f = e.corner_forces
    assert f.min() >= -TOL
    for i in (0, 1):
        fz = e.force_in_foot[i, 2]
        if not contact[i]:
            assert np.all(e.force_in_world[i] == 0) and np.all(f[4 * i : 4 * i + 4] == 0)
            continue
        assert fz >= -TOL
        fx, fy = e.force_in_foot[i, :2]
        assert abs(fx) <= MU * fz + TOL and abs(fy) <= MU * fz + TOL
        if fz > 1e-3:
            x, y = e.cop_in_foot[2 * i : 2 * i + 2]
            assert CORNERS[:, 0].min() - 1e-7 <= x <= CORNERS[:, 0].max() + 1e-7
            assert CORNERS[:, 1].min() - 1e-7 <= y <= CORNERS[:, 1].max() + 1e-7
            # the corner forces carry F_z (QP 2's equality)
            assert f[4 * i : 4 * i + 4].sum() == pytest.approx(fz, rel=1e-6, abs=1e-6)
        if cone:
            w = np.r_[e.force_in_foot[i], e.moment_in_foot[i]]
            assert _in_cone_by_generators(w, tol=1e-4 * max(1.0, fz))


def _generators(mu=MU):
    """Wrenches (about the foot origin) of the friction-pyramid edges at each corner."""
    gens = []
    for x, y in CORNERS:
        for sx in (-1, 1):
            for sy in (-1, 1):
                f = np.array([sx * mu, sy * mu, 1.0])
                p = np.array([x, y, 0.0])
                gens.append(np.r_[f, np.cross(p, f)])
    return np.array(gens).T  # (6, 16)


def _in_cone_by_generators(w, tol):
    """Is w a non-negative combination of the generators (up to tol)? An LP."""
    gen = _generators()
    res = linprog(np.zeros(gen.shape[1]), A_eq=gen, b_eq=w, bounds=(0, None), method="highs")
    if res.status == 0:
        return True
    # allow a small slack: min ||gen a - w||_1 with a >= 0
    n = gen.shape[1]
    c = np.r_[np.zeros(n), np.ones(12)]
    a_eq = np.hstack([gen, np.eye(6), -np.eye(6)])
    res = linprog(c, A_eq=a_eq, b_eq=w, bounds=(0, None), method="highs")
    return res.status == 0 and res.fun <= tol


@pytest.mark.parametrize("constraints", ["pyramid-cop", "cwc"])
@pytest.mark.parametrize("mode", ["weighted", "exact"])
def test_random_cases_satisfy_all_constraints(constraints, mode):
    rng = np.random.default_rng(7)
    for _ in range(40):
        feet, rot, acc, contact = _random_case(rng)
        e = run_static(feet, contact, acc_world=acc, feet_rot=rot, mu=MU,
                       qp1_constraints=constraints, qp2_mode=mode)  # fmt: skip
        assert e.found, e.reason
        _check(e, contact, cone=constraints == "cwc")


def test_contact_wrench_cone_rows_match_the_generator_cone():
    rows = contact_wrench_cone(CORNERS, MU).matrix
    gen = _generators()
    vals = rows @ gen  # every generator inside every face ...
    assert vals.max() <= 1e-12
    # ... and every face (but the redundant f_z >= 0) touched by >= 3 generators
    tight = (np.abs(vals) < 1e-12).sum(axis=1)
    assert np.all(tight[np.arange(len(rows)) != 8] >= 3)
    rng = np.random.default_rng(3)
    agree = 0
    for _ in range(300):
        w = np.r_[rng.normal(scale=[40, 40]), 100.0, rng.normal(scale=[8, 8, 6])]
        inside_h = bool(np.all(rows @ w <= 1e-9))
        agree += inside_h == _in_cone_by_generators(w, tol=1e-9)
    assert agree == 300


def test_cwc_bounds_the_yaw_moment_where_the_pyramid_does_not():
    # a pure yaw-moment demand (H_dot_z = 500 N*m) on one foot
    feet = np.array([[0.0, 0.0, -0.85], [0.3, 0.3, -0.85]])
    target = np.array([0, 0, 100 * G, 0, 0, 500.0])
    rot = np.tile(np.eye(3), (2, 1, 1))
    mz = {}
    for kind in ("pyramid-cop", "cwc"):
        est = ContactForceEstimator(
            static_robot(feet, mu=MU),
            EstimatorConfig.preset("paper", qp1_constraints=kind, qp1_weight=1e-9),
        )
        prob, _ = est.qp1.build((True, False), feet, rot, target)
        x = est.solver.solve(prob).x
        mz[kind] = x[5]
        if kind == "cwc":  # inside the cone built from the corner pyramids
            assert _in_cone_by_generators(x[:6], tol=1e-6 * x[2])
    assert mz["pyramid-cop"] == pytest.approx(500.0, rel=1e-6)  # unbounded yaw
    assert mz["cwc"] < 0.3 * 500.0
