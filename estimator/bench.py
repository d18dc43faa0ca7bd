"""Microseconds per 1 kHz sample of the whole pipeline, per backend and variant.

    python -m estimator.bench [--seconds 3] [--variants paper,full-dynamics]

Records ``--seconds`` of the scripted SURALP walk (``suralp_env``, for the
samples only), then times ``ContactForceEstimator.update`` (both QPs, the
orientation filter, kinematics, Kalman smoothing) on every sample for each
variant x backend, and one ``mj_step`` of the SURALP model in the same run.
Prints the median and 90th percentile in us and the ratio to one ``mj_step``.
Targets (issue 3): default backend <= 30 us median, OSQP path <= 80 us.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import mujoco
import numpy as np

from .config import EstimatorConfig
from .pipeline import ContactForceEstimator
from .sample import Sample

BACKENDS = ("daqp", "osqp", "qpsolvers:quadprog", "qpsolvers:osqp")


def mj_step_us(model: mujoco.MjModel, qpos: np.ndarray, ctrl: np.ndarray, n: int = 2000) -> float:
    """Median time of one ``mj_step`` from a walking state, us."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        mujoco.mj_step(model, data)
        times[i] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


def time_variant(robot, cfg: EstimatorConfig, samples: list[Sample]) -> np.ndarray:
    """Wall time of ``update`` per sample (us), after one warm-up pass."""
    est = ContactForceEstimator(robot, cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in samples[:200]:
            est.update(s)
        est.reset()
        times = np.empty(len(samples))
        for i, s in enumerate(samples):
            t0 = time.perf_counter()
            est.update(s)
            times[i] = time.perf_counter() - t0
    return times * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seconds", type=float, default=3.0, help="walk time to sample")
    ap.add_argument("--variants", default="paper,full-dynamics")
    ap.add_argument("--backends", default=",".join(BACKENDS))
    args = ap.parse_args(argv)
    from suralp_env.rollout import record_walk

    from .evaluate import suralp_robot

    rec = record_walk(seed=0, max_episode_steps=int(round(args.seconds / 0.01)))
    env = rec.env
    robot = suralp_robot(env)
    s = rec.sensors
    dt = float(rec.t_s[1] - rec.t_s[0])
    samples = [
        Sample(accelerometer=s["accelerometer"][i], gyro=s["gyro"][i],
               joint_pos=s["joint_pos"][i], joint_vel=s["joint_vel"][i],
               joint_effort=s["joint_effort"][i], contact=rec.planned_contact[i], dt_s=dt)
        for i in range(len(rec.t_s))
    ]  # fmt: skip
    step_us = mj_step_us(env.model, env.data.qpos.copy(), env.data.ctrl.copy())
    print(f"{len(samples)} samples; one mj_step of the SURALP model: {step_us:.1f} us (median)")
    print(f"{'variant':16s} {'backend':20s} {'median us':>10s} {'p90 us':>8s} {'x mj_step':>10s}")
    for variant in args.variants.split(","):
        base = EstimatorConfig.preset(variant)
        for backend in args.backends.split(","):
            cfg = dataclasses.replace(base, solver=backend)
            t = time_variant(robot, cfg, samples)
            med = float(np.median(t))
            print(f"{variant:16s} {backend:20s} {med:10.1f} {np.percentile(t, 90):8.1f} "
                  f"{med / step_us:10.2f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
