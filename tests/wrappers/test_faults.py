"""Force-sensor fault detection: injected faults found on the right corner, in time.

One 4 s scripted walk is recorded once (truth + the paper-preset estimate); faults
are injected into its truth through `ForceSensorArray`, so the fault's corner and
start time are known independently of the monitor.
"""

import numpy as np
import pytest

import suralp_env
from suralp_env.model import TABLE_I_CORNERS_IN_FOOT
from wrappers.estimated import EstimatedForceObservation
from wrappers.fault_tolerant import FaultTolerantForceObservation
from wrappers.faults import FaultMonitor, FaultMonitorConfig, time_to_phase_end_s
from wrappers.sensed import ForceSensorArray, ForceSensorModel, SensorFault

ZERO = np.zeros(12, dtype=np.float32)
POINTS = np.asarray(TABLE_I_CORNERS_IN_FOOT)


@pytest.fixture(scope="module")
def walk():
    env = EstimatedForceObservation(suralp_env.SuralpWalkEnv(info_level="substeps"), "paper")
    env.reset(seed=0)
    rec = {"truth": [], "est": [], "phase": [], "t": []}
    for _ in range(400):
        _, _, term, trunc, info = env.step(ZERO)
        rec["truth"].append(info["truth"]["corner_forces"])
        rec["est"].append(info["estimated_corner_forces_substeps"])
        rec["phase"].append(info["planned_phase"])
        rec["t"].append(info["sensors"]["t_s"])
        assert not (term or trunc)
    out = {k: np.concatenate(v) for k, v in rec.items()}
    plan = env.unwrapped.plan.phase
    out["left"] = time_to_phase_end_s(plan, 0.001)[: len(out["t"])]
    return out


def monitor_on(walk, faults, seed=0):
    rng = np.random.default_rng(seed)
    sensors = ForceSensorArray(ForceSensorModel.realistic(faults=tuple(faults)), 8, 0.001)
    sensors.reset(rng, 10.1)
    mon = FaultMonitor(POINTS)
    for i in range(0, len(walk["t"]), 10):
        sl = slice(i, i + 10)
        reading = sensors.read(walk["truth"][sl], walk["t"][sl], rng)
        mon.update(reading, walk["est"][sl], walk["phase"][sl], walk["t"][sl], walk["left"][sl])
    return mon


# (kind, corner, start s, magnitude, delay bound s, expected kind). Bounds: the
# delay measured for these cases (sensor seeds 0-3, same to the ms) plus margin.
CASES = [
    ("offset", 5, 1.0, 80.0, 0.6, "offset"),  # L2 in stance: stance test, 0.46 s
    ("offset", 2, 1.0, -80.0, 1.3, "offset"),  # R3 in swing at 1 s: 1.04 s
    ("drift", 1, 1.0, 40.0, 1.8, None),  # 1.38 s; kind guess not reliable
    ("dropout", 4, 1.0, 0.0, 0.1, "dropout"),  # L1 in stance: 0.05 s
]


@pytest.mark.parametrize(("kind", "corner", "start", "mag", "bound", "expect"), CASES)
def test_injected_fault_is_flagged_on_its_corner(walk, kind, corner, start, mag, bound, expect):
    mon = monitor_on(walk, [SensorFault(kind, corner, start, mag)])
    assert np.flatnonzero(mon.flags).tolist() == [corner]
    delay = mon.detected_at_s[corner] - start
    assert 0 <= delay <= bound
    if expect is not None:
        assert mon.kinds[corner] == expect
    else:
        assert mon.kinds[corner] in ("offset", "drift")


def test_frozen_loaded_corner_is_flagged_within_30_ms(walk):
    corner = 6
    loaded = np.flatnonzero((walk["truth"][:, corner] > 100) & (walk["t"] > 1.0))
    start = float(walk["t"][loaded[0]])
    mon = monitor_on(walk, [SensorFault("frozen", corner, start)])
    assert np.flatnonzero(mon.flags).tolist() == [corner]
    assert mon.kinds[corner] == "frozen"
    assert 0 <= mon.detected_at_s[corner] - start <= 0.03


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fault_free_walk_raises_no_flag(walk, seed):
    mon = monitor_on(walk, [], seed=seed)
    assert not mon.flags.any()
    assert np.isnan(mon.detected_at_s).all()


def test_nan_samples_are_skipped_not_raised():
    mon = FaultMonitor(POINTS)
    s = np.full((10, 8), 100.0)
    s[3, 2] = np.nan
    mon.update(s, np.full((10, 8), 100.0), np.ones(10, int), np.arange(10) * 1e-3)
    assert mon.invalid_samples == 1 and not mon.flags.any()
    with pytest.raises(ValueError, match="sensed and estimated"):
        mon.update(np.zeros((10, 6)), np.zeros((10, 6)), np.ones(10), np.zeros(10))
    with pytest.raises(ValueError, match="swing_allowance_n"):
        FaultMonitorConfig(swing_allowance_n=-1.0)


def run_wrapper(faults, steps, substitute=True):
    model = ForceSensorModel.realistic(faults=tuple(faults))
    inner = suralp_env.SuralpWalkEnv(info_level="substeps")
    env = FaultTolerantForceObservation(inner, model, substitute=substitute)
    obs, _ = env.reset(seed=0)
    out = []
    for _ in range(steps):
        obs, _, _, _, info = env.step(ZERO)
        out.append((obs, info))
    return env, out


def test_substitution_puts_the_estimate_in_place_of_a_flagged_corner():
    corner = 5  # L2, +150 N from 0.6 s: the swing test flags it in the first left swing
    env, out = run_wrapper([SensorFault("offset", corner, 0.6, 150.0)], 140)
    sl = env.observation_structure["corner_forces"]
    cop_sl = env.observation_structure["cop"]
    obs, info = out[-1]
    assert info["fault_flags"].tolist() == [c == corner for c in range(8)]
    assert info["fault_kinds"][corner] == "offset"
    np.testing.assert_allclose(
        obs[sl][corner], info["estimated_corner_forces"][corner], rtol=1e-5, atol=1e-3
    )
    others = [c for c in range(8) if c != corner]
    np.testing.assert_allclose(obs[sl][others], info["sensed_corner_forces"][-1][others], atol=1e-3)
    np.testing.assert_allclose(obs[cop_sl], info["fault_tolerant_cop"], atol=1e-6)
    # before the flag the reading itself was appended
    first = next(i for i, (_, inf) in enumerate(out) if inf["fault_flags"].any())
    o0, i0 = out[first - 1]
    np.testing.assert_allclose(o0[sl], i0["sensed_corner_forces"][-1], atol=1e-3)


def test_nan_reading_does_not_raise_in_a_rollout(monkeypatch):
    model = ForceSensorModel.realistic()
    env = FaultTolerantForceObservation(suralp_env.SuralpWalkEnv(), model)
    env.reset(seed=0)
    read = env.sensors.read

    def nan_read(*args, **kwargs):
        x = read(*args, **kwargs)
        x[:, 3] = np.nan
        return x

    monkeypatch.setattr(env.sensors, "read", nan_read)
    for _ in range(20):
        obs, _, _, _, info = env.step(ZERO)
    assert np.isfinite(obs).all()  # the estimate stands in for the NaN corner
    assert info["fault_monitor_invalid_samples"] == 200
