"""Microseconds per 1 kHz sample of the whole pipeline, per core, backend and variant.

    python -m estimator.tools.bench [--seconds 3] [--variants paper,full-dynamics,effort-aware]
                              [--cold]

Records ``--seconds`` of the scripted SURALP walk (``suralp_env``, for the
samples only), then times ``ContactForceEstimator.update`` (both QPs, the
orientation filter, kinematics, Kalman smoothing) on every sample for each
variant x backend, on the compiled core (``core="compiled"``, daqp only) and on
the Python reference (``core="python"``), the compiled core's batch entry point
``update_arrays`` on 10-sample control steps (per sample), and one ``mj_step`` of
the SURALP model in the same run. Prints median, p90 and p99 in us and the ratio
of the median to one ``mj_step``; then the time to the first estimate in a fresh
process (numba's on-disk cache; ``--cold`` also times a compile from scratch into
an empty cache). Targets (issue 12): ``paper`` <= 15 us and <= 0.5 x mj_step,
``effort-aware`` <= 25 us and <= 0.8 x, ``full-dynamics`` <= 20 us.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
import warnings

import mujoco
import numpy as np

from estimator.config import EstimatorConfig
from estimator.errors import ConfigError
from estimator.pipeline import ContactForceEstimator
from estimator.sample import Sample
from suralp_env.cli import parser, positive_float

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


def time_batches(robot, cfg: EstimatorConfig, rec, k: int = 10) -> np.ndarray:
    """Wall time per sample (us) of ``update_arrays`` on k-sample control steps."""
    est = ContactForceEstimator(robot, cfg)
    s, n = rec.sensors, len(rec.t_s)
    dt = float(rec.t_s[1] - rec.t_s[0])
    times = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for rep in range(2):  # the first pass warms up
            est.reset()
            for j in range(0, n - k + 1, k):
                sl = slice(j, j + k)
                t0 = time.perf_counter()
                est.update_arrays(s["accelerometer"][sl], s["gyro"][sl], s["joint_pos"][sl],
                                  rec.planned_contact[sl], dt, joint_vel=s["joint_vel"][sl],
                                  joint_effort=s["joint_effort"][sl])  # fmt: skip
                if rep:
                    times.append((time.perf_counter() - t0) / k)
    return np.array(times) * 1e6


_FRESH = """
import time; t0 = time.perf_counter()
import numpy as np
from estimator import ContactForceEstimator, EstimatorConfig, Sample
from wrappers.suralp import suralp_robot
from estimator.compiled import cache_stats
import suralp_env
env = suralp_env.SuralpWalkEnv()
robot = suralp_robot(env)
t1 = time.perf_counter()
est = ContactForceEstimator(robot, EstimatorConfig.preset("effort-aware"))
est.update(Sample(accelerometer=[0, 0, 9.81], gyro=np.zeros(3), joint_pos=np.zeros(12),
                  joint_effort=np.zeros(12), contact=[True, True], dt_s=1e-3))
t2 = time.perf_counter()
hits, misses = cache_stats()
print(t1 - t0, t2 - t1, misses, hits)
"""


def fresh_process(cache_dir: str | None = None) -> tuple[float, float, int, int]:
    """(imports + model s, first estimate s, cache misses, hits) in a new interpreter."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _FRESH], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    a, b, m, h = out.stdout.split()[-4:]
    return float(a), float(b), int(m), int(h)


def _row(name: str, backend: str, t: np.ndarray, step_us: float) -> None:
    med = float(np.median(t))
    print(f"{name:30s} {backend:20s} {med:10.1f} {np.percentile(t, 90):8.1f} "
          f"{np.percentile(t, 99):8.1f} {med / step_us:10.2f}")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = parser("estimator.tools.bench", __doc__)
    ap.add_argument(
        "--seconds", type=positive_float, default=3.0, help="walk time to sample, s (1 kHz samples)"
    )
    ap.add_argument(
        "--variants", default="paper,full-dynamics,effort-aware", help="comma-separated presets"
    )
    ap.add_argument("--backends", default="daqp,osqp", help=f"comma-separated, of {BACKENDS}")
    ap.add_argument("--cold", action="store_true", help="also time a compile from scratch")
    args = ap.parse_args(argv)
    from suralp_env.rollout import record_walk
    from wrappers.suralp import suralp_robot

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
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
    print(f"{'variant / core':30s} {'backend':20s} {'median us':>10s} {'p90 us':>8s} "
          f"{'p99 us':>8s} {'x mj_step':>10s}")  # fmt: skip
    for variant in args.variants.split(","):
        base = EstimatorConfig.preset(variant)
        compiled = dataclasses.replace(base, core="compiled")
        try:
            _row(f"{variant} compiled", "daqp (C)", time_variant(robot, compiled, samples),
                 step_us)  # fmt: skip
            _row(f"{variant} compiled batch", "daqp (C)", time_batches(robot, compiled, rec),
                 step_us)  # fmt: skip
        except ConfigError as err:  # the core refuses this configuration: say why, go on
            print(f"{variant} compiled: not run ({err})")
        for backend in args.backends.split(","):
            cfg = dataclasses.replace(base, solver=backend, core="python")
            _row(f"{variant} python", backend, time_variant(robot, cfg, samples), step_us)
    a, b, m, h = fresh_process()
    print(f"fresh process: imports + model {a:.2f} s, first estimate {b:.2f} s "
          f"(compiled functions loaded from the cache: {h}, compiled: {m})")  # fmt: skip
    if args.cold:
        with tempfile.TemporaryDirectory() as d:
            a, b, m, h = fresh_process(d)
            print(f"empty cache: first estimate {b:.1f} s (compiled: {m}); again: "
                  f"{fresh_process(d)[1]:.2f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
