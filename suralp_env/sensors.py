"""Sensor models for the raw IMU, encoder and joint-effort signals.

Randomness comes from the env's named episode streams (``"imu"``, ``"encoders"``,
``"effort"``; `suralp_env.streams`).

Off by default: the env then returns MuJoCo's ideal readings. `SensorNoise.realistic`
gives values typical of a MEMS IMU (e.g. ADIS16470-class: gyro noise density
~0.003 deg/s/sqrt(Hz), accelerometer ~0.02 m/s^2 rms at 1 kHz) and a 17-bit
absolute encoder on the joint side; treat them as an order of magnitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from suralp_env.compiled import effort_reading
from suralp_env.constants import N_JOINTS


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
        accel_bias_mps2: constant accelerometer bias (3,), m/s^2, IMU frame, the same
            in every episode (a calibration offset).
        gyro_bias_radps: constant gyro bias (3,), rad/s, IMU frame, every episode.
        accel_bias_std: std of a constant accelerometer bias drawn per episode, per
            axis (m/s^2), added to ``accel_bias_mps2`` (turn-on bias repeatability).
        gyro_bias_std: the same for the gyro, rad/s.

    The constant biases hold for a whole episode, drawn from the IMU's generator
    (the episode's ``"imu"`` stream) at the first reading after `SensorModel.reset`,
    so an episode's seed fixes them; the random-walk bias starts at 0 on top of them.
    """

    accel_noise_std: float = 0.0
    gyro_noise_std: float = 0.0
    accel_bias_walk_std: float = 0.0
    gyro_bias_walk_std: float = 0.0
    encoder_resolution_rad: float = 0.0
    joint_vel_noise_std: float = 0.0
    accel_bias_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bias_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias_std: float = 0.0
    gyro_bias_std: float = 0.0

    def __post_init__(self) -> None:
        for name in _BIAS_VECTORS:
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.isfinite(v).all():
                raise ValueError(f"SensorNoise.{name} must be 3 finite values, got {v}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        for name, value in self.__dict__.items():
            if name in _BIAS_VECTORS:
                continue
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
        return not any(any(v) if k in _BIAS_VECTORS else v for k, v in self.__dict__.items())


_BIAS_VECTORS = ("accel_bias_mps2", "gyro_bias_radps")


class SensorModel:
    """Applies a `SensorNoise` to raw samples; keeps the IMU bias state.

    Attributes:
        accel_bias, gyro_bias: (3,) random-walk bias now (m/s^2, rad/s).
        accel_const_bias, gyro_const_bias: (3,) this episode's constant bias.
    """

    def __init__(self, noise: SensorNoise) -> None:
        self.noise = noise
        self.accel_bias = np.zeros(3)
        self.gyro_bias = np.zeros(3)
        self.accel_const_bias = np.zeros(3)
        self.gyro_const_bias = np.zeros(3)
        self._draw = True
        self._ideal = (None, True)  # (noise, noise.is_ideal): computed once per noise

    def is_ideal(self) -> bool:
        """True if the noise model changes nothing (`SensorNoise.is_ideal`, cached)."""
        if self._ideal[0] is not self.noise:
            self._ideal = (self.noise, self.noise.is_ideal)
        return self._ideal[1]

    def reset(self) -> None:
        """A new episode: random-walk bias to 0, constant bias drawn at the next reading."""
        self.accel_bias[:] = 0.0
        self.gyro_bias[:] = 0.0
        self._draw = True

    def _draw_constant_bias(self, rng: np.random.Generator) -> None:
        nz = self.noise
        for out, fixed, std in (
            (self.accel_const_bias, nz.accel_bias_mps2, nz.accel_bias_std),
            (self.gyro_const_bias, nz.gyro_bias_radps, nz.gyro_bias_std),
        ):
            out[:] = fixed
            if std > 0:
                out += rng.normal(0.0, std, 3)
        self._draw = False

    def apply(
        self,
        raw: dict[str, np.ndarray],
        imu_rng: np.random.Generator,
        encoder_rng: np.random.Generator,
    ) -> None:
        """Corrupt ``raw`` (from `SuralpPhysics.raw_samples`, n rows) in place; the IMU
        and the encoders draw from their own generators."""
        nz = self.noise
        rng = imu_rng
        if self.is_ideal():
            return
        if self._draw:
            self._draw_constant_bias(rng)
        n = raw["accelerometer"].shape[0]
        for key, bias, const, walk, white in (
            ("accelerometer", self.accel_bias, self.accel_const_bias, nz.accel_bias_walk_std,
             nz.accel_noise_std),
            ("gyro", self.gyro_bias, self.gyro_const_bias, nz.gyro_bias_walk_std,
             nz.gyro_noise_std),
        ):  # fmt: skip
            if walk > 0:
                path = bias + np.cumsum(rng.normal(0.0, walk, (n, 3)), axis=0)
                bias[:] = path[-1]
            else:
                path = bias
            path = path + const
            raw[key] = raw[key] + path + (rng.normal(0.0, white, (n, 3)) if white > 0 else 0.0)
        if nz.encoder_resolution_rad > 0:
            res = nz.encoder_resolution_rad
            raw["joint_pos"] = np.round(raw["joint_pos"] / res) * res
        if nz.joint_vel_noise_std > 0:
            raw["joint_vel"] = raw["joint_vel"] + encoder_rng.normal(
                0.0, nz.joint_vel_noise_std, raw["joint_vel"].shape
            )


@dataclass(frozen=True)
class EffortModel:
    """A joint-effort reading from motor currents: what it gets wrong (SI units).

    reading = (1 + gain_error) * (tau + coulomb * tanh(qdot / v_eps) + viscous * qdot)
              + white noise, quantised.
    The motor must overcome its gear's friction, so the current-implied torque is the
    joint torque plus friction; the estimator does not know the friction.

    Attributes:
        gain_error_std: std of the per-joint torque-constant error, drawn per episode
            (0.03: a 3% error, typical of an uncalibrated current-to-torque map).
        coulomb_nm: gear Coulomb friction, N m (2 N m: a harmonic drive at this size).
        viscous_nms: gear viscous friction, N m s/rad.
        noise_std_nm: white noise of the current reading, N m.
        quantum_nm: quantisation step of the reading, N m (0: none).
        velocity_epsilon: velocity scale smoothing the Coulomb sign, rad/s.
    """

    gain_error_std: float = 0.0
    coulomb_nm: float = 0.0
    viscous_nms: float = 0.0
    noise_std_nm: float = 0.0
    quantum_nm: float = 0.0
    velocity_epsilon: float = 0.01

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"EffortModel.{name} must be finite and >= 0, got {value}")
        if self.velocity_epsilon <= 0:
            raise ValueError("EffortModel.velocity_epsilon must be > 0")

    @classmethod
    def realistic(cls) -> EffortModel:
        """3% gain error, 2 N m Coulomb and 0.5 N m s/rad viscous friction, 1 N m noise,
        0.05 N m quantum: the error budget of an uncalibrated current reading through a
        harmonic drive (gear friction is the largest term)."""
        return cls(
            gain_error_std=0.03,
            coulomb_nm=2.0,
            viscous_nms=0.5,
            noise_std_nm=1.0,
            quantum_nm=0.05,
        )

    @property
    def is_ideal(self) -> bool:
        return not (
            self.gain_error_std
            or self.coulomb_nm
            or self.viscous_nms
            or self.noise_std_nm
            or self.quantum_nm
        )


class EffortSensor:
    """Applies an `EffortModel`; holds the per-episode gain errors."""

    def __init__(self, model: EffortModel, n_joints: int = N_JOINTS) -> None:
        self.model = model
        self.gain = np.ones(n_joints)
        self._ideal = (None, True)  # (model, model.is_ideal): computed once per model

    def reset(self, rng: np.random.Generator) -> None:
        """Draw this episode's per-joint gain errors."""
        std = self.model.gain_error_std
        self.gain = 1.0 + (rng.normal(0.0, std, self.gain.shape) if std > 0 else 0.0)

    def is_ideal(self) -> bool:
        """True if the effort model changes nothing (`EffortModel.is_ideal`, cached)."""
        em = self.model
        if self._ideal[0] is not em:
            self._ideal = (em, em.is_ideal)
        return self._ideal[1]

    def apply(self, raw: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        """Turn ``raw["joint_effort"]`` (true torque, (n, 12)) into a reading, in place:
        ``gain * ((tau + c tanh(qd / eps)) + b qd)`` plus noise, quantised."""
        if self.is_ideal():
            return
        em = self.model
        qd = raw["joint_vel"]  # apply before the encoder model: friction sees true speed
        t = qd / em.velocity_epsilon
        np.tanh(t, out=t)
        noise = rng.normal(0.0, em.noise_std_nm, t.shape) if em.noise_std_nm > 0 else None
        gain = self.gain
        if not isinstance(gain, np.ndarray):  # 1.0 without a gain error
            gain = np.full(t.shape[1], gain)
        # the sum and products in this order (a sum or product of two terms is the
        # same in either order), compiled: `compiled.effort_reading`
        raw["joint_effort"] = effort_reading(
            t, raw["joint_effort"], qd, gain, noise, em.coulomb_nm, em.viscous_nms, em.quantum_nm
        )
