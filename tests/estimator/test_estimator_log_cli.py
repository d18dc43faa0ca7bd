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
from estimator.tools.cli import main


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


def test_cli_holds_a_glitched_sample_and_recovers(tmp_path):
    """The batch entry point: a log with NaN in one sample's joint_effort and a 1e30 in
    another's gyro; those rows are held with the field's name, the others equal a run
    over the log without them."""
    rec = simulate(load_model(), 40, settle=300)
    good = [Sample(accelerometer=r["accelerometer"], gyro=r["gyro"], joint_pos=r["joint_pos"],
                   joint_vel=r["joint_vel"], joint_effort=r["joint_effort"], contact=[True, True],
                   dt_s=1e-3) for r in rec]  # fmt: skip
    bad = [Sample(**{**vars(s)}) for s in good]
    bad[10].joint_effort = bad[10].joint_effort.copy()
    bad[10].joint_effort[2] = np.nan
    bad[25].gyro = np.array([0.0, 1e30, 0.0])
    model = tmp_path / "robot.xml"
    model.write_text(biped_xml())
    outs = {}
    skipped = [s for k, s in enumerate(good) if k not in (10, 25)]
    for name, samples in (("skipped", skipped), ("bad", bad)):
        log, out = tmp_path / f"{name}.npz", tmp_path / f"{name}_est.npz"
        save_samples(log, samples, joint_names=JOINTS)
        args = ["run", str(log), "--model", str(model), "--out", str(out), "--imu-site", "imu",
                "--foot-sites", "right_sole,left_sole",
                "--contact-points=" + ";".join(f"{x},{y}" for x, y in CORNERS),
                "--friction", "0.8", "--preset", "effort-aware"]  # fmt: skip
        assert main(args) == 0
        outs[name] = load_estimates(out)
    b, g = outs["bad"], outs["skipped"]
    assert not b["found"][10] and "joint_effort" in str(b["reason"][10])
    assert not b["found"][25] and "gyro" in str(b["reason"][25])
    assert np.isfinite(b["corner_forces_smoothed"]).all()
    np.testing.assert_array_equal(b["corner_forces_smoothed"][10], b["corner_forces_smoothed"][9])
    keep = np.ones(40, dtype=bool)
    keep[[10, 25]] = False
    assert b["found"][keep].all() and g["found"].all()
    for key in ("corner_forces", "corner_forces_smoothed", "force_in_world", "contact"):
        np.testing.assert_array_equal(b[key][keep], g[key])
