"""Sensor models for the raw IMU and encoder signals (all randomness from the env's rng).

Off by default: the env then returns MuJoCo's ideal readings. `SensorNoise.realistic`
gives values typical of a MEMS IMU (e.g. ADIS16470-class: gyro noise density
~0.003 deg/s/sqrt(Hz), accelerometer ~0.02 m/s^2 rms at 1 kHz) and a 17-bit
absolute encoder on the joint side; treat them as an order of magnitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorNoise:
    """Noise and quantisation of the raw signals (SI units, per 1 kHz sample).

    Attributes:
        accel_noise_std: accelerometer white noise, m/s^2.
        gyro_noise_std: gyro white noise, rad/s.
        accel_bias_walk_std: accelerometer bias random-walk step per sample, m/s^2.
        gyro_bias_walk_std: gyro bias random-walk step per sample, rad/s.
        encoder_resolution_rad: joint-position quantum (0: none).
        joint_vel_noise_std: joint-velocity white noise, rad/s.
    """

    accel_noise_std: float = 0.0
    gyro_noise_std: float = 0.0
    accel_bias_walk_std: float = 0.0
    gyro_bias_walk_std: float = 0.0
    encoder_resolution_rad: float = 0.0
    joint_vel_noise_std: float = 0.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"SensorNoise.{name} must be finite and >= 0, got {value}")

    @classmethod
    def realistic(cls) -> SensorNoise:
        """Mild noise typical of a MEMS IMU and 17-bit joint encoders."""
        return cls(
            accel_noise_std=0.02,
            gyro_noise_std=0.002,
            accel_bias_walk_std=1e-5,
            gyro_bias_walk_std=1e-6,
            encoder_resolution_rad=2 * np.pi / 2**17,
            joint_vel_noise_std=0.005,
        )

    @property
    def is_ideal(self) -> bool:
        return not any(self.__dict__.values())


class SensorModel:
    """Applies a `SensorNoise` to raw samples; keeps the IMU bias state."""

    def __init__(self, noise: SensorNoise) -> None:
        self.noise = noise
        self.accel_bias = np.zeros(3)
        self.gyro_bias = np.zeros(3)

    def reset(self) -> None:
        self.accel_bias[:] = 0.0
        self.gyro_bias[:] = 0.0

    def apply(self, raw: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        """Corrupt ``raw`` (from `SuralpPhysics.raw_samples`, n rows) in place."""
        nz = self.noise
        if nz.is_ideal:
            return
        n = raw["accelerometer"].shape[0]
        for key, bias, walk, white in (
            ("accelerometer", self.accel_bias, nz.accel_bias_walk_std, nz.accel_noise_std),
            ("gyro", self.gyro_bias, nz.gyro_bias_walk_std, nz.gyro_noise_std),
        ):
            if walk > 0:
                path = bias + np.cumsum(rng.normal(0.0, walk, (n, 3)), axis=0)
                bias[:] = path[-1]
            else:
                path = bias
            raw[key] = raw[key] + path + (rng.normal(0.0, white, (n, 3)) if white > 0 else 0.0)
        if nz.encoder_resolution_rad > 0:
            res = nz.encoder_resolution_rad
            raw["joint_pos"] = np.round(raw["joint_pos"] / res) * res
        if nz.joint_vel_noise_std > 0:
            raw["joint_vel"] = raw["joint_vel"] + rng.normal(
                0.0, nz.joint_vel_noise_std, raw["joint_vel"].shape
            )
