"""The Mahony attitude filter and the per-corner random-walk Kalman smoother."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.geometry import mat_to_quat, quat_to_mat
from estimator.kalman import CornerKalman
from estimator.orientation import MahonyFilter

UP = np.array([0.0, 0.0, 9.81])


def _tilt_error_rad(q_est, rot_true):
    up_est = quat_to_mat(q_est).T @ np.array([0, 0, 1.0])
    up_true = rot_true.T @ np.array([0, 0, 1.0])
    return np.arccos(np.clip(up_est @ up_true, -1, 1))


def test_first_sample_aligns_with_gravity():
    rot = quat_to_mat(np.array([0.9, 0.3, -0.2, 0.25]) / np.linalg.norm([0.9, 0.3, -0.2, 0.25]))
    f = MahonyFilter()
    q = f.update(np.zeros(3), rot.T @ UP, 1e-3)
    assert _tilt_error_rad(q, rot) < 1e-9


def test_tilt_converges_from_a_wrong_start():
    rot = quat_to_mat(mat_to_quat(quat_to_mat(np.array([0.95, 0.2, 0.1, 0.0]) / np.linalg.norm(
        [0.95, 0.2, 0.1, 0.0]))))  # fmt: skip
    f = MahonyFilter(kp=2.0, ki=0.0)
    f.update(np.zeros(3), UP, 1e-3)  # starts level: wrong by ~25 deg
    err0 = _tilt_error_rad(f.quat, rot)
    for _ in range(3000):  # 3 s at 1 kHz, time constant 0.5 s
        f.update(np.zeros(3), rot.T @ UP, 1e-3)
    assert err0 > 0.3 and _tilt_error_rad(f.quat, rot) < 1e-2


def test_gyro_integration_follows_a_constant_rate():
    f = MahonyFilter(kp=0.0, ki=0.0)
    f.update(np.zeros(3), UP, 1e-3)
    w = np.array([0.0, 0.0, 1.0])  # yaw 1 rad/s for 1 s
    for _ in range(1000):
        f.update(w, UP, 1e-3)
    yaw = 2 * np.arctan2(f.quat[3], f.quat[0])
    assert yaw == pytest.approx(1.0, abs=1e-9)


def test_state_round_trip_and_reset():
    f = MahonyFilter()
    f.update(np.zeros(3), UP, 1e-3)
    f.update(np.array([0.1, 0.2, 0.3]), UP + 1.0, 1e-3)
    state = f.get_state()
    q = f.update(np.array([0.5, 0, 0]), UP, 1e-3).copy()
    f.set_state(state)
    np.testing.assert_array_equal(f.update(np.array([0.5, 0, 0]), UP, 1e-3), q)
    f.reset()
    np.testing.assert_array_equal(f.quat, [1, 0, 0, 0])


def test_kalman_starts_at_zero_and_reaches_its_steady_gain():
    k = CornerKalman(8, process_var=1.0, measurement_var=100.0)
    x = k.update(np.full(8, 100.0))
    gain1 = 1.0 / 101.0  # P0 = 0: first gain Q / (Q + R)
    np.testing.assert_allclose(x, 100.0 * gain1)
    for _ in range(2000):
        k.update(np.full(8, 100.0))
    p_minus = (1 + np.sqrt(1 + 4 * 100.0)) / 2  # Riccati: P-^2 - Q P- - Q R = 0
    assert k.gain == pytest.approx(p_minus / (p_minus + 100.0), rel=1e-9)
    np.testing.assert_allclose(k.x, 100.0, rtol=1e-9)
    k.reset()
    assert np.all(k.x == 0) and k.p == 0.0


def test_kalman_without_a_prior_starts_at_its_first_measurement():
    """P0 = inf: the limit of the Kalman equations (gain -> 1, posterior -> R); then the
    ordinary recursion from P = R."""
    q, r = 100.0, 100.0
    k = CornerKalman(3, process_var=q, measurement_var=r, initial_var=np.inf)
    assert k.gain == 1.0
    z0 = np.array([26.9, 0.0, 101.3])
    np.testing.assert_array_equal(k.update(z0), z0)
    assert k.p == r
    gain2 = (r + q) / (r + q + r)
    assert k.gain == pytest.approx(gain2, rel=1e-15)
    np.testing.assert_allclose(k.update(z0 + 10.0), z0 + 10.0 * gain2, rtol=1e-15)
    big = CornerKalman(3, process_var=q, measurement_var=r, initial_var=1e15)
    big.update(z0)
    np.testing.assert_allclose(big.x, z0, rtol=1e-12)  # the limit it stands for
    k.reset()
    assert np.all(k.x == 0) and k.p == np.inf
    for bad in (dict(initial_var=np.nan), dict(measurement_var=np.inf), dict(process_var=-1)):
        with pytest.raises(ValueError, match="Kalman variances"):
            CornerKalman(3, **bad)
