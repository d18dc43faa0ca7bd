"""IMU attitude: a Mahony complementary filter on gyro + accelerometer.

The state is the quaternion q (wxyz) world <- IMU frame. The accelerometer corrects
roll and pitch only (yaw is integrated from the gyro, starting at 0); the correction
is skipped while the measured specific force is far from |g| (the robot accelerating).
"""

from __future__ import annotations

import math

import numpy as np


class MahonyFilter:
    """Mahony (2008) filter, explicit complementary form.

    Args:
        kp: proportional gain on the gravity-direction error [rad/s per unit error];
            the tilt converges with a time constant ~1/kp s.
        ki: integral gain (gyro-bias estimate) [rad/s^2 per unit error].
        gravity_norm: |g| [m/s^2] used for gating.
        accel_gate: the correction is used only while ``| |a| / |g| - 1 | < accel_gate``.

    The first :meth:`update` after :meth:`reset` aligns roll and pitch with the
    accelerometer (yaw 0) instead of integrating.
    """

    def __init__(
        self,
        kp: float = 0.5,
        ki: float = 0.01,
        gravity_norm: float = 9.81,
        accel_gate: float = 0.3,
    ) -> None:
        self.kp, self.ki = float(kp), float(ki)
        self.gravity_norm, self.accel_gate = float(gravity_norm), float(accel_gate)
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.reset()

    def reset(self) -> None:
        """Forget the attitude and the bias estimate."""
        self._q = [1.0, 0.0, 0.0, 0.0]
        self._bias = [0.0, 0.0, 0.0]
        self._initialised = False
        self.quat[:] = self._q

    def get_state(self) -> tuple:
        """Opaque copy of the filter state (for tests and rollbacks)."""
        return (tuple(self._q), tuple(self._bias), self._initialised)

    def set_state(self, state: tuple) -> None:
        """Restore a state from :meth:`get_state`."""
        self._q, self._bias, self._initialised = list(state[0]), list(state[1]), state[2]
        self.quat[:] = self._q

    def update(self, gyro: np.ndarray, accel: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance by one sample.

        Args:
            gyro: (3,) [rad/s] IMU frame. accel: (3,) [m/s^2] specific force, IMU frame.
            dt_s: [s].

        Returns:
            (4,) quaternion wxyz world <- IMU (a reused array: copy it to keep it).
        """
        ax, ay, az = float(accel[0]), float(accel[1]), float(accel[2])
        an = math.sqrt(ax * ax + ay * ay + az * az)
        if not self._initialised:
            self._q = _tilt_from_accel(ax, ay, az, an)
            self._initialised = True
            self.quat[:] = self._q
            return self.quat
        w, x, y, z = self._q
        gx, gy, gz = float(gyro[0]), float(gyro[1]), float(gyro[2])
        if an > 0 and abs(an / self.gravity_norm - 1.0) < self.accel_gate:
            ax, ay, az = ax / an, ay / an, az / an
            # estimated "up" direction in the IMU frame: R^T (0, 0, 1)
            vx = 2 * (x * z - w * y)
            vy = 2 * (y * z + w * x)
            vz = 1 - 2 * (x * x + y * y)
            ex, ey, ez = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx
            b = self._bias
            b[0] += self.ki * ex * dt_s
            b[1] += self.ki * ey * dt_s
            b[2] += self.ki * ez * dt_s
            gx += self.kp * ex + b[0]
            gy += self.kp * ey + b[1]
            gz += self.kp * ez + b[2]
        else:
            b = self._bias
            gx, gy, gz = gx + b[0], gy + b[1], gz + b[2]
        # exact quaternion exponential of the body rate over dt
        th = math.sqrt(gx * gx + gy * gy + gz * gz) * dt_s
        if th > 1e-12:
            s = math.sin(th / 2) / (th / dt_s)
            c = math.cos(th / 2)
            dx, dy, dz = gx * s, gy * s, gz * s
        else:
            c, dx, dy, dz = 1.0, 0.5 * gx * dt_s, 0.5 * gy * dt_s, 0.5 * gz * dt_s
        qw = w * c - x * dx - y * dy - z * dz
        qx = w * dx + x * c + y * dz - z * dy
        qy = w * dy - x * dz + y * c + z * dx
        qz = w * dz + x * dy - y * dx + z * c
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        self._q = [qw / n, qx / n, qy / n, qz / n]
        self.quat[:] = self._q
        return self.quat


def _tilt_from_accel(ax: float, ay: float, az: float, an: float) -> list[float]:
    """Quaternion (yaw 0) rotating the measured up direction onto world z."""
    if an <= 0:
        return [1.0, 0.0, 0.0, 0.0]
    ux, uy, uz = ax / an, ay / an, az / an
    # rotation taking u (IMU frame) to (0,0,1): axis u x z, angle acos(uz)
    kx, ky = uy, -ux
    s = math.sqrt(kx * kx + ky * ky)
    if s < 1e-12:
        return [1.0, 0.0, 0.0, 0.0] if uz > 0 else [0.0, 1.0, 0.0, 0.0]
    ang = math.atan2(s, uz)
    h = math.sin(ang / 2) / s
    return [math.cos(ang / 2), kx * h, ky * h, 0.0]
