"""The .npz sample log round-trips, and the CLI runs an estimator over a log."""

from __future__ import annotations

import numpy as np
import pytest
from estimator_biped import CORNERS, JOINTS, biped_xml, load_model, simulate

from estimator import (
    ContactForceEstimator,
    EstimatorConfig,
    Sample,
    ShapeError,
    load_estimates,
    load_samples,
    save_samples,
)
from estimator.cli import main


def _log(n=40):
    rec = simulate(load_model(), n, settle=300)
    return [Sample(accelerometer=r["accelerometer"], gyro=r["gyro"], joint_pos=r["joint_pos"],
                   joint_vel=r["joint_vel"], contact=[True, k % 20 < 10], dt_s=1e-3,
                   orientation=r["imu_quat"]) for k, r in enumerate(rec)]  # fmt: skip


def test_sample_log_round_trip(tmp_path):
    samples = _log()
    path = tmp_path / "log.npz"
    save_samples(path, samples, joint_names=JOINTS, time_s=np.arange(len(samples)) * 1e-3)
    log = load_samples(path)
    assert log.joint_names == JOINTS
    assert log.meta["time_s"].shape == (len(samples),)
    assert int(log.meta["format_version"]) == 1
    for a, b in zip(samples, log.samples, strict=True):
        for field in ("accelerometer", "gyro", "joint_pos", "joint_vel", "orientation", "contact"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert b.joint_effort is None and a.dt_s == b.dt_s
    with np.load(path) as z:
        assert z["joint_pos"].shape == (len(samples), 12) and z["contact"].dtype == bool


def test_load_rejects_bad_shapes(tmp_path):
    path = tmp_path / "bad.npz"
    arrays = dict(accelerometer=np.zeros((5, 3)), gyro=np.zeros((5, 3)),
                  joint_pos=np.zeros((4, 12)), contact=np.ones((5, 2), bool),
                  dt_s=np.full(5, 1e-3))  # fmt: skip
    np.savez(path, **arrays)
    with pytest.raises(ShapeError, match="joint_pos"):
        load_samples(path)


def test_cli_run_matches_the_library(tmp_path, biped_robot):
    samples = _log()
    log, model, out = tmp_path / "log.npz", tmp_path / "robot.xml", tmp_path / "est.npz"
    save_samples(log, samples, joint_names=JOINTS)
    model.write_text(biped_xml())
    code = main(["run", str(log), "--model", str(model), "--out", str(out),
                 "--imu-site", "imu", "--foot-sites", "right_sole,left_sole",
                 "--contact-points=" + ";".join(f"{x},{y}" for x, y in CORNERS),
                 "--friction", "0.8",
                 "--preset", "full-dynamics", "--set", "orientation_source=known"])  # fmt: skip
    assert code == 0
    got = load_estimates(out)
    assert got["corner_forces"].shape == (len(samples), 8)
    assert got["cop_in_foot"].shape == (len(samples), 4)
    assert got["found"].all()
    est = ContactForceEstimator(
        biped_robot, EstimatorConfig.preset("full-dynamics", orientation_source="known")
    )
    ref = np.array([est.update(s).corner_forces_smoothed for s in samples])
    np.testing.assert_allclose(got["corner_forces_smoothed"], ref, rtol=1e-12, atol=1e-9)
