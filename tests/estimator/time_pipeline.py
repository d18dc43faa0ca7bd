"""Median wall time of ``ContactForceEstimator.update`` per 1 kHz sample.

Run from the repo root:  ``python tests/estimator/time_pipeline.py``

Uses the small test biped of ``estimator_biped.py`` standing still; the contact flags
cycle DS / RS / DS / LS (100 samples each) so every QP pattern is exercised. Prints, per
preset and backend, the median and 90th percentile of ``update`` and of the time spent
in the QP solver calls, plus two machine-speed references: one ``mj_step`` of the test
model and one bare ``daqp.solve`` of a double-support QP 1.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimator_biped import CORNERS, JOINTS, load_model, simulate  # noqa: E402

from estimator import ContactForceEstimator, EstimatorConfig, RobotDescription, Sample  # noqa: E402

PATTERN = [(True, True), (True, False), (True, True), (False, True)]


def main() -> None:
    model = load_model(trunk_com_x=0.02)
    robot = RobotDescription.from_mujoco(
        model, root_joint="root", joint_names=JOINTS, imu_site="imu",
        foot_sites=("right_sole", "left_sole"), contact_points_in_foot=CORNERS, friction=0.8,
    )  # fmt: skip
    rec = simulate(model, 400, settle=500)
    samples = [
        Sample(accelerometer=r["accelerometer"], gyro=r["gyro"], joint_pos=r["joint_pos"],
               joint_vel=r["joint_vel"], contact=PATTERN[(k // 100) % 4], dt_s=1e-3)
        for k, r in enumerate(rec)
    ]  # fmt: skip
    print(f"{'preset':14s} {'solver':20s} {'update med':>10s} {'p90':>7s} {'QP med':>7s}  [us]")
    for preset in ("paper", "full-dynamics"):
        for solver in ("daqp", "osqp", "qpsolvers:daqp", "qpsolvers:quadprog"):
            est = ContactForceEstimator(robot, EstimatorConfig.preset(preset, solver=solver))
            times, qp = [], []
            for _ in range(5):
                est.reset()
                for s in samples:
                    t0 = time.perf_counter()
                    e = est.update(s)
                    times.append((time.perf_counter() - t0) * 1e6)
                    qp.append(e.solve_time_us)
            print(f"{preset:14s} {solver:20s} {np.median(times):10.1f} "
                  f"{np.percentile(times, 90):7.1f} {np.median(qp):7.1f}")  # fmt: skip
    data = mujoco.MjData(model)
    t = []
    for _ in range(2000):
        t0 = time.perf_counter()
        mujoco.mj_step(model, data)
        t.append((time.perf_counter() - t0) * 1e6)
    print(f"reference: one mj_step of the test biped {np.median(t):.1f} us")
    est = ContactForceEstimator(robot, EstimatorConfig.preset("paper"))
    est.update(samples[0])
    kin = robot.kinematics.forward(est.orientation.quat, samples[0].joint_pos)
    prob, _ = est.qp1.build((True, True), kin.feet_pos_rel_com, kin.feet_rot, est._target)
    import daqp

    t = []
    for _ in range(2000):
        t0 = time.perf_counter()
        daqp.solve(prob.P, prob.q, prob.A, prob.upper, prob.lower, prob.sense)
        t.append((time.perf_counter() - t0) * 1e6)
    print(f"reference: one bare daqp.solve of a double-support QP 1 {np.median(t):.1f} us")


if __name__ == "__main__":
    main()
