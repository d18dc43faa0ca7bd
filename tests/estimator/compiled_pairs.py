"""Helpers of the compiled-core equivalence tests: a reference (``core="python"``) and
a compiled estimator on the same robot and config, and the comparison of their
estimates (forces to 1e-6 N, flags, reasons and constraint names exactly)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from estimator import ContactForceEstimator, EstimatorConfig, EstimatorWarning, Sample, scaling

TOL_N = 1e-6
PRESETS = ("paper", "full-dynamics", "effort-aware")
_FORCES = ("corner_forces", "corner_forces_smoothed", "force_in_world", "force_in_foot")
_MOMENTS = ("moment_in_world", "moment_in_foot", "target_wrench")


def run_rule_thresholds(robot):
    """The robot's scaled contact thresholds with the run-length lift-off test and no
    touchdown height gate (the rules before the windowed test and the gate)."""
    th = scaling.contact_thresholds(robot.weight_n, robot.foot_length_m)
    return dataclasses.replace(th, off_leg_rule="run", on_max_height_m=None)


def pair(robot, preset: str, **kw) -> tuple[ContactForceEstimator, ContactForceEstimator]:
    """(reference, compiled) estimators of ``preset`` with ``kw`` overrides."""
    ref = ContactForceEstimator(robot, EstimatorConfig.preset(preset, core="python", **kw))
    com = ContactForceEstimator(robot, EstimatorConfig.preset(preset, core="compiled", **kw))
    assert ref.core is None and com.core is not None
    return ref, com


def assert_same(a, b, where: str = "") -> None:
    """One estimate of each path: forces to TOL_N, flags, reasons and names exactly."""
    assert (a.found, a.reason) == (b.found, b.reason), where
    np.testing.assert_array_equal(a.contact, b.contact, err_msg=where)
    assert a.active_constraints == b.active_constraints, where
    for name in _FORCES:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=TOL_N,
                                   err_msg=f"{name} {where}")  # fmt: skip
    for name in _MOMENTS:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-7,
                                   err_msg=f"{name} {where}")  # fmt: skip
    np.testing.assert_allclose(a.cop_in_foot, b.cop_in_foot, rtol=0, atol=1e-9, err_msg=where)


def assert_batch_row(a, batch, i: int, where: str = "") -> None:
    """Row ``i`` of an `EstimateBatch` against the reference's estimate ``a``."""
    assert (a.found, a.reason) == (bool(batch.found[i]), batch.reason(i)), where
    assert_same(a, batch.estimate(i), where)
    for name in ("corner_forces", "corner_forces_smoothed", "force_in_world"):
        np.testing.assert_allclose(getattr(a, name), getattr(batch, name)[i], rtol=0,
                                   atol=TOL_N, err_msg=f"{name} {where}")  # fmt: skip


def walk_samples(rec, efforts: bool = True, contact=None) -> list[Sample]:
    """The samples of a recorded walk (``contact`` (T, 2): flags instead of the plan)."""
    s, dt = rec.sensors, float(rec.t_s[1] - rec.t_s[0])
    flags = rec.planned_contact if contact is None else contact
    return [
        Sample(accelerometer=s["accelerometer"][i], gyro=s["gyro"][i],
               joint_pos=s["joint_pos"][i], joint_vel=s["joint_vel"][i],
               joint_effort=s["joint_effort"][i] if efforts else None,
               contact=flags[i], dt_s=dt)
        for i in range(len(rec.t_s))
    ]  # fmt: skip


def run_both(robot, preset: str, samples, **kw) -> list[str]:
    """Both paths over ``samples``, compared sample by sample; the reasons seen."""
    ref, com = pair(robot, preset, **kw)
    reasons = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EstimatorWarning)
        for i, s in enumerate(samples):
            a = ref.update(s)
            assert_same(a, com.update(s), f"{preset} sample {i}")
            reasons.append(a.reason)
    return reasons


def stack(samples: list[Sample]) -> dict:
    """``update_arrays`` keyword arguments of a list of samples (every optional field
    given in all of them or left out)."""
    out = dict(
        accelerometer=np.stack([s.accelerometer for s in samples]),
        gyro=np.stack([s.gyro for s in samples]),
        joint_pos=np.stack([s.joint_pos for s in samples]),
        contact=np.stack([s.contact for s in samples]),
        dt_s=np.array([s.dt_s for s in samples]),
    )
    for name in ("joint_vel", "orientation", "joint_effort"):
        if getattr(samples[0], name) is not None:
            out[name] = np.stack([getattr(s, name) for s in samples])
    return out


def run_batches(robot, preset: str, samples, k: int = 10, contacts: list | None = None,
                **kw) -> list[str]:  # fmt: skip
    """The reference's `update` per sample against the compiled ``update_arrays`` on
    ``k``-sample batches; the reasons seen (and the reference's contact flags appended
    to ``contacts`` if given)."""
    ref, com = pair(robot, preset, **kw)
    reasons = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EstimatorWarning)
        for j in range(0, len(samples), k):
            chunk = samples[j : j + k]
            batch = com.update_arrays(**stack(chunk))
            for i, s in enumerate(chunk):
                a = ref.update(s)
                assert_batch_row(a, batch, i, f"{preset} sample {j + i}")
                reasons.append(a.reason)
                if contacts is not None:
                    contacts.append(tuple(a.contact.tolist()))
    last_ref, last_com = ref.last, com.last
    assert_same(last_ref, last_com, "last")
    return reasons
