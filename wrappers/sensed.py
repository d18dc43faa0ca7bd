"""`SensorForceObservation`: the same force features from simulated force sensors.

Each contact point carries a load cell. `ForceSensorModel` turns the simulator's
true normal force (the step's ``truth["corner_forces"]``, 1 kHz) into a reading:

    reading = quantise(saturate(lag(f_true) + bias + noise)) with faults on top

Realistic defaults (`ForceSensorModel.realistic()`): a 1 kN load cell with a
12-bit converter (0.25 N steps), 2 N rms noise (0.2% of full scale), a bias of
up to +-5 N (zero drift between calibrations), a 2 ms first-order lag (an 80 Hz
anti-aliasing filter), saturation at 1 kN. These are typical datasheet figures
of compact strain-gauge load cells, not a particular part.
Faults (`SensorFault`): ``offset`` (a jump), ``drift`` (a ramp), ``frozen`` (the
output sticks), ``dropout`` (the output reads 0: a broken wire).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import gymnasium as gym
import numpy as np
from numba import njit

from suralp_env.params import normalise_fields
from suralp_env.stepinfo import publish_substeps, substeps
from wrappers.base import ForceFeatureWrapper
from wrappers.features import MIN_FOOT_FORCE_N

FaultKind = Literal["offset", "drift", "frozen", "dropout"]


@dataclass(frozen=True)
class SensorFault:
    """A fault of one corner sensor.

    Attributes:
        kind: "offset", "drift", "frozen" or "dropout".
        corner: index 0..2n-1 in [R1..R4, L1..L4] order.
        start_s: episode time it begins, s.
        magnitude: N for "offset", N/s for "drift"; unused otherwise.
    """

    kind: FaultKind
    corner: int
    start_s: float
    magnitude: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("offset", "drift", "frozen", "dropout"):
            raise ValueError(f"fault kind must be offset/drift/frozen/dropout, got {self.kind!r}")
        if self.start_s < 0:
            raise ValueError(f"fault start_s must be >= 0, got {self.start_s}")


@dataclass(frozen=True)
class ForceSensorModel:
    """Corner load-cell model (SI units). All zero: ideal sensors.

    Attributes:
        noise_std_n: white noise per 1 kHz sample, N.
        bias_range_n: each sensor's bias drawn per episode from U(-b, b), N.
        quantum_n: quantisation step, N (0: none).
        saturation_n: readings are clipped to [0, saturation_n] (inf: none).
        lag_s: first-order lag time constant, s (0: none).
        faults: faults injected at fixed times.
        random_fault_rate_per_min: rate of random faults (kind, corner, start drawn
            from the episode's ``"load_cells"`` stream), per minute of episode; 0
            disables.
        random_fault_magnitudes: (offset N, drift N/s) of random faults.
    """

    noise_std_n: float = 0.0
    bias_range_n: float = 0.0
    quantum_n: float = 0.0
    saturation_n: float = float("inf")
    lag_s: float = 0.0
    faults: tuple[SensorFault, ...] = field(default_factory=tuple)
    random_fault_rate_per_min: float = 0.0
    random_fault_magnitudes: tuple[float, float] = (80.0, 40.0)

    def __post_init__(self) -> None:
        normalise_fields(self, {"random_fault_magnitudes": (2,)})
        faults = tuple(self.faults)
        if not all(isinstance(f, SensorFault) for f in faults):
            raise TypeError(f"ForceSensorModel.faults must be SensorFault objects, got {faults!r}")
        object.__setattr__(self, "faults", faults)
        for name in (
            "noise_std_n",
            "bias_range_n",
            "quantum_n",
            "lag_s",
            "random_fault_rate_per_min",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"ForceSensorModel.{name} must be finite and >= 0, got {v}")
        if not self.saturation_n > 0:
            raise ValueError(f"saturation_n must be > 0, got {self.saturation_n}")

    @classmethod
    def realistic(cls, **overrides) -> ForceSensorModel:
        """Typical 1 kN strain-gauge load cells (see the module docstring)."""
        kw = dict(
            noise_std_n=2.0, bias_range_n=5.0, quantum_n=0.25, saturation_n=1000.0, lag_s=0.002
        )
        kw.update(overrides)
        return cls(**kw)


class ForceSensorArray:
    """State of the sensors of one episode: biases, lag filter, faults."""

    def __init__(self, model: ForceSensorModel, n_sensors: int, dt_s: float) -> None:
        self.model = model
        self.n = n_sensors
        self.dt_s = dt_s
        self.reset(np.random.default_rng(0), 0.0)

    def reset(self, rng: np.random.Generator, episode_s: float) -> None:
        """Draw biases and random faults for an episode of ``episode_s`` seconds."""
        m = self.model
        self.bias = (
            rng.uniform(-m.bias_range_n, m.bias_range_n, self.n)
            if m.bias_range_n
            else (np.zeros(self.n))
        )
        self.lagged = None
        self.last_input: np.ndarray | None = None
        self.glitches = 0  # non-finite inputs replaced, this episode
        self.frozen_value = np.full(self.n, np.nan)
        faults = list(m.faults)
        if m.random_fault_rate_per_min > 0:
            count = rng.poisson(m.random_fault_rate_per_min * episode_s / 60.0)
            kinds = ("offset", "drift", "frozen", "dropout")
            for _ in range(count):
                kind = kinds[int(rng.integers(4))]
                mag = {
                    "offset": m.random_fault_magnitudes[0] * rng.choice((-1, 1)),
                    "drift": m.random_fault_magnitudes[1] * rng.choice((-1, 1)),
                }.get(kind, 0.0)
                faults.append(
                    SensorFault(
                        kind,
                        int(rng.integers(self.n)),
                        float(rng.uniform(0, episode_s)),
                        float(mag),
                    )
                )
        for f in faults:
            if not 0 <= f.corner < self.n:
                raise ValueError(f"fault corner {f.corner} outside 0..{self.n - 1}")
        self.faults = tuple(faults)
        # a step ending before this time has no fault to apply (NaN starts never fire)
        self._first_fault_s = min((f.start_s for f in faults if f.start_s == f.start_s),
                                  default=np.inf)  # fmt: skip

    def read(self, true_forces: np.ndarray, t_s: np.ndarray, rng: np.random.Generator):
        """Readings (k, n) in N for true forces (k, n) at times t_s (k,).

        A non-finite input (a glitch upstream) holds that sensor's previous input
        (0 at the start) and is counted in ``self.glitches``; it never reaches the
        lag filter's state."""
        m = self.model
        x = np.asarray(true_forces, dtype=float)
        if self.last_input is None:
            self.last_input = np.zeros(self.n)
        noise = rng.normal(0.0, m.noise_std_n, x.shape) if m.noise_std_n > 0 else x
        lag = m.lag_s > 0
        alpha = self.dt_s / (m.lag_s + self.dt_s) if lag else 0.0
        start = lag and self.lagged is None  # the filter starts at the first input
        if start:
            self.lagged = np.empty(self.n)
        prev = self.lagged if lag else self.bias  # (unused without a lag)
        # with no fault to apply in between, the saturation and quantisation in the same
        # compiled pass (which reads ``x`` with its strides: no contiguous copy first)
        last = not t_s[-1] >= self._first_fault_s
        x, glitches = _read(
            x, self.last_input, prev, start, alpha, lag, self.bias, noise, m.noise_std_n > 0,
            last, m.saturation_n, m.quantum_n,
        )  # fmt: skip
        self.glitches += glitches
        if last:
            return x
        for f in self.faults:
            on = t_s >= f.start_s
            if not on.any():
                continue
            c = f.corner
            if f.kind == "offset":
                x[on, c] += f.magnitude
            elif f.kind == "drift":
                x[on, c] += f.magnitude * (t_s[on] - f.start_s)
            elif f.kind == "dropout":
                x[on, c] = 0.0
            elif f.kind == "frozen":
                if np.isnan(self.frozen_value[c]):
                    self.frozen_value[c] = x[np.argmax(on), c]
                x[on, c] = self.frozen_value[c]
        return _saturate_quantise(x, m.saturation_n, m.quantum_n)


@njit(cache=True)
def _read(x, held, prev, start, alpha, lag, bias, noise, has_noise, last, saturation, quantum):
    """The readings of ``x`` (k, n), a new C-contiguous array, and the glitches held:

    - a non-finite input holds that sensor's previous input (``held`` (n,): the last
      row's, updated in place; rows in order, so a held value is finite);
    - the first-order lag ``prev += alpha (x_i - prev)`` row by row, from and into
      ``prev`` (n,) (if ``lag``; ``start``: ``prev`` begins at the first input);
    - plus ``bias`` (n,), plus ``noise`` (k, n) if ``has_noise``;
    - if ``last`` (no fault comes after), `_saturate_quantise`.

    Compiled: ~15 tiny numpy calls less; each value the same operations as before."""
    y = np.empty(x.shape)
    glitches = 0
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            v = x[i, j]
            if not np.isfinite(v):
                v = held[j]
                glitches += 1
            held[j] = v
            if lag:
                if start and i == 0:
                    prev[j] = v
                prev[j] = prev[j] + alpha * (v - prev[j])
                v = prev[j]
            v = v + bias[j]
            if has_noise:
                v = v + noise[i, j]
            y[i, j] = v
    if last:
        _saturate_quantise(y, saturation, quantum)
    return y, glitches


@njit(cache=True)
def _saturate_quantise(x, saturation, quantum):
    """``x`` clipped to [0, saturation] and rounded to multiples of ``quantum`` (half
    to even, as ``np.round``; none for ``quantum`` 0), in place."""
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            v = min(max(x[i, j], 0.0), saturation)
            x[i, j] = np.rint(v / quantum) * quantum if quantum > 0 else v
    return x


class SensorForceObservation(ForceFeatureWrapper):
    """Appends corner forces and CoP read from simulated corner force sensors.

    Args:
        env: a ``SuralpWalk-v0`` env (possibly wrapped).
        sensor_model: `ForceSensorModel`; default `ForceSensorModel.realistic()`,
            ``ForceSensorModel()`` for ideal sensors.
        include_contact: also append contact flags [right, left] (a foot whose
            sensed total exceeds `features.MIN_FOOT_FORCE_N`).

    Info keys added: ``sensed_cop`` (4,) m at the last substep, ``sensor_faults_active``
    (8,) bool, ``sensor_glitches`` (int, non-finite inputs held this episode). Per
    substep (`suralp_env.stepinfo.substeps`, and ``info`` at ``info_level="substeps"``):
    ``sensed_corner_forces`` (k, 8) N.
    """

    def __init__(
        self,
        env: gym.Env,
        sensor_model: ForceSensorModel | None = None,
        *,
        include_contact: bool = False,
    ) -> None:
        super().__init__(env, include_contact=include_contact)
        self.sensor_model = ForceSensorModel.realistic() if sensor_model is None else sensor_model
        inner = env.unwrapped
        self.sensors = ForceSensorArray(
            self.sensor_model, 2 * self.n_corners, inner.robot.timestep_s
        )

    def _reset_source(self) -> None:
        # the sensors' own stream: the env's physics, pushes and noise stay paired
        # with the other feedback conditions of the same seed
        inner = self.env.unwrapped
        self._rng = inner.episode_rng("load_cells")
        self.sensors.reset(self._rng, inner.plan.params.duration_s)

    def _features(self, info):
        sub = substeps(self.env)
        t = sub["sensors"]["t_s"]
        reading = self.sensors.read(sub["truth"]["corner_forces"], t, self._rng)
        last = reading[-1]
        cop, totals = self._cop_totals(last)  # the feet's totals: numpy's sums of each
        contact = totals > MIN_FOOT_FORCE_N
        publish_substeps(self.env, info, sensed_corner_forces=reading)
        info["sensed_cop"] = cop
        info["sensor_glitches"] = self.sensors.glitches
        active = np.zeros(2 * self.n_corners, dtype=bool)
        for f in self.sensors.faults:
            if t[-1] >= f.start_s:
                active[f.corner] = True
        info["sensor_faults_active"] = active
        return last, cop, contact
