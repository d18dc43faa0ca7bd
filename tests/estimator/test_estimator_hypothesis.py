"""Property-based tests (hypothesis) of the estimator's input handling, every preset.

Truth: a run over the same simulated samples without the bad ones. Properties:
- a sample with NaN/inf or a value beyond `InputLimits` in any field is held
  (``found=False``, reason names the field, the previous estimate returned) and every
  later output is bit-identical to the run that never saw it;
- any sequence of arbitrary samples raises nothing but the documented `ShapeError` /
  `ValueError` (and `MissingInputError` for `effort-aware` without efforts) and never
  puts NaN or inf in any output.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings

import numpy as np
import pytest
from estimator_biped import CORNERS, JOINTS, load_model, simulate
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from estimator import (
    ContactForceEstimator,
    EstimatorConfig,
    MissingInputError,
    RobotDescription,
    Sample,
    ShapeError,
)
from estimator.sample import _ARRAY_FIELDS

PRESETS = ("paper", "full-dynamics", "effort-aware")
N_GOOD = 40
SETTINGS = settings(
    max_examples=25, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)  # fmt: skip


@functools.cache
def good_samples() -> tuple[Sample, ...]:
    """Standing, then the left foot flagged off: every sample field filled."""
    rec = simulate(load_model(trunk_com_x=0.02), N_GOOD, settle=300)
    return tuple(
        Sample(accelerometer=r["accelerometer"], gyro=r["gyro"], joint_pos=r["joint_pos"],
               joint_vel=r["joint_vel"], joint_effort=r["joint_effort"],
               orientation=r["imu_quat"], contact=[True, k < N_GOOD // 2], dt_s=1e-3)
        for k, r in enumerate(rec)
    )  # fmt: skip


@functools.cache
def robot() -> RobotDescription:
    return RobotDescription.from_mujoco(
        load_model(), root_joint="root", joint_names=JOINTS, imu_site="imu",
        foot_sites=("right_sole", "left_sole"), contact_points_in_foot=CORNERS, friction=0.8,
    )  # fmt: skip


@functools.cache
def reference(preset: str) -> tuple:
    """The estimates of a run over `good_samples` alone."""
    est = ContactForceEstimator(robot(), EstimatorConfig.preset(preset))
    return tuple(est.update(s) for s in good_samples())


BAD_FLOATS = st.sampled_from([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e30, -1e30])


@st.composite
def bad_sample(draw, good: Sample) -> tuple[Sample, str]:
    """``good`` with one field made bad; returns it and the field's name."""
    name = draw(st.sampled_from((*_ARRAY_FIELDS, "dt_s")))
    if name == "dt_s":
        value = draw(st.sampled_from([np.nan, np.inf, 1e300, 1e-300, 10.0]))
        return dataclasses.replace(good, dt_s=value), name
    arr = getattr(good, name).copy()
    k = draw(st.integers(0, arr.size - 1))
    arr[k] = draw(BAD_FLOATS)
    if name == "orientation" and np.isfinite(arr).all():
        arr = arr * draw(st.sampled_from([0.0, 0.5, 3.0]))  # no longer a unit quaternion
    return dataclasses.replace(good, **{name: arr}), name


def _assert_same(a, b) -> None:
    for f in ("corner_forces", "corner_forces_smoothed", "force_in_world", "moment_in_world",
              "cop_in_foot", "target_wrench", "contact"):  # fmt: skip
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert (a.found, a.reason) == (b.found, b.reason)


@pytest.mark.parametrize("preset", PRESETS)
@SETTINGS
@given(data=st.data())
def test_bad_samples_are_held_and_change_nothing_after(preset, data):
    ref = reference(preset)
    good = good_samples()
    where = data.draw(st.lists(st.integers(1, N_GOOD - 1), min_size=1, max_size=4, unique=True))
    est = ContactForceEstimator(robot(), EstimatorConfig.preset(preset))
    for k, s in enumerate(good):
        if k in where:
            for _ in range(data.draw(st.integers(1, 3))):  # a burst of glitches
                bad, name = data.draw(bad_sample(good[data.draw(st.integers(0, N_GOOD - 1))]))
                held = est.update(bad)
                assert not held.found and name in held.reason, held.reason
                np.testing.assert_array_equal(held.corner_forces, ref[k - 1].corner_forces)
                np.testing.assert_array_equal(held.force_in_world, ref[k - 1].force_in_world)
        _assert_same(est.update(s), ref[k])


def _floats(shape, lo=-1e3, hi=1e3):
    """Arrays mostly in a plausible range, sometimes anything (NaN, inf, huge)."""
    return st.one_of(
        st.lists(st.floats(lo, hi), min_size=shape, max_size=shape),
        st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=shape,
                 max_size=shape),
    ).map(np.array)  # fmt: skip


@st.composite
def any_sample(draw, n_joints: int = 12):
    """A sample built from arbitrary values; sometimes a wrong shape or dt (which must
    raise ShapeError / ValueError, nothing else)."""
    n = n_joints if draw(st.integers(0, 9)) else draw(st.integers(0, 14))
    kw = dict(
        accelerometer=draw(_floats(3, -50, 50)), gyro=draw(_floats(3, -20, 20)),
        joint_pos=draw(_floats(n, -3, 3)), contact=draw(st.lists(st.booleans(), min_size=2,
                                                                   max_size=2)),
        dt_s=draw(st.one_of(st.just(1e-3), st.floats(-1.0, 2.0), st.floats())),
    )  # fmt: skip
    if draw(st.booleans()):
        kw["joint_vel"] = draw(_floats(n, -30, 30))
    if draw(st.integers(0, 4)):
        kw["joint_effort"] = draw(_floats(n, -500, 500))
    if draw(st.booleans()):
        kw["orientation"] = draw(_floats(4, -1, 1))
    if not draw(st.integers(0, 19)):
        kw["accelerometer"] = draw(_floats(draw(st.integers(0, 5)), -50, 50))
    return kw


@pytest.mark.parametrize(
    ("preset", "overrides"),
    [("paper", {}), ("paper", {"contact_source": "estimated", "orientation_source": "auto"}),
     ("full-dynamics", {}), ("effort-aware", {}),
     ("effort-aware", {"contact_source": "plan", "method": "pinv"})],
)  # fmt: skip
@SETTINGS
@given(seq=st.lists(any_sample(), min_size=1, max_size=8))
def test_arbitrary_samples_raise_only_documented_errors_and_never_nan(preset, overrides, seq):
    est = ContactForceEstimator(robot(), EstimatorConfig.preset(preset, **overrides))
    good = good_samples()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # EstimatorWarning on a failed QP is documented
        for k, kw in enumerate(seq):
            try:
                s = Sample(**kw)
                e = est.update(s)
            except ShapeError:
                continue
            except MissingInputError as err:  # effort-aware without joint_effort
                assert "joint_effort" in str(err) and kw.get("joint_effort") is None
                continue
            except ValueError as err:
                assert "dt_s" in str(err)
                continue
            for f in ("force_in_world", "moment_in_world", "force_in_foot", "moment_in_foot",
                      "cop_in_foot", "corner_forces", "corner_forces_smoothed",
                      "target_wrench"):  # fmt: skip
                assert np.isfinite(getattr(e, f)).all(), (f, e.reason)
            if not e.found:
                assert e.reason != "ok"
            # a good sample after anything is still estimated and finite
            e = est.update(good[k % N_GOOD])
            assert np.isfinite(e.corner_forces_smoothed).all()


def test_nan_effort_does_not_poison_effort_aware():
    """The evaluation's case: one NaN in joint_effort; every later estimate finite and
    identical to a run without it."""
    good = good_samples()
    ref = reference("effort-aware")
    est = ContactForceEstimator(robot(), EstimatorConfig.preset("effort-aware"))
    for k, s in enumerate(good):
        if k == 10:
            eff = s.joint_effort.copy()
            eff[3] = np.nan
            held = est.update(dataclasses.replace(s, joint_effort=eff))
            assert not held.found and held.reason == "non-finite joint_effort in sample"
        _assert_same(est.update(s), ref[k])
