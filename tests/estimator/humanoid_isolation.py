"""Where the effort-aware error on the synthetic bipeds comes from, against the
simulator's own truth.

    python tests/estimator/humanoid_isolation.py [--out docs/results] [--duration 6.0]

Per robot of ``estimator_humanoids.py``, the scenario of ``humanoid_table.py``, then:

- the samples' consistency: ``(qvel[k+1] - qvel[k]) / dt`` against the simulator's
  ``qacc[k]`` (largest error relative to the largest |qacc|);
- ``effort-aware`` as in the table (40 Hz low-pass on the differentiated encoder
  velocities and gyro), then with no low-pass (cut-offs 0), then with the inverse
  dynamics fed the simulator's state and accelerations (``qpos``, ``qvel``, ``qacc``:
  base orientation, angular velocity and acceleration, joint accelerations) in place
  of the differentiated ones, with estimated and with true contacts (and those corners
  before the Kalman smoother); and with only the base's accelerations from the
  simulator (the differentiated gyro and the IMU lever arm's share).

Corner RMSE in % of m g and as a multiple of the wrench floor (``humanoid_table``).
Writes ``humanoids_isolation.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimator_humanoids import BIPEDS, DURATION_S, simulate  # noqa: E402
from humanoid_table import describe, run, wrench_floor_n  # noqa: E402

from estimator import ContactForceEstimator, EstimatorConfig  # noqa: E402
from estimator.dynamics import free_joint_wrench  # noqa: E402


def _python_dynamics(est: ContactForceEstimator):
    """``est``'s `InverseDynamicsWrench`, which the injections below replace: only the
    Python path calls it (the compiled core computes the same inside its own call)."""
    if est.core is not None:
        raise ValueError("injected dynamics need the Python path: build the estimator "
                         "with core='python'")  # fmt: skip
    return est.dynamics


def with_true_accelerations(est: ContactForceEstimator, rec: dict) -> ContactForceEstimator:
    """``est`` (``core="python"``) whose inverse dynamics ignores the sensors and takes
    sample k's state and accelerations from the simulator (``rec["qpos"|"qvel"|"qacc"]``);
    samples must be fed in order from the first. The effort rows then use that same
    state."""
    dyn = _python_dynamics(est)
    kin, d, v = dyn.kin, dyn.data, dyn.kin.root_dofadr
    a = kin.root_qposadr
    k = iter(range(len(rec["t_s"])))

    def target(*_args) -> np.ndarray:
        i = next(k)
        d.qpos[:], d.qvel[:], d.qacc[:] = rec["qpos"][i], rec["qvel"][i], rec["qacc"][i]
        d.qpos[a : a + 3] = 0.0  # the estimator's convention: base at the origin
        d.qvel[v : v + 3] = 0.0  # (its linear velocity does not enter)
        mujoco.mj_inverse(dyn.model, d)
        r = d.xmat[kin.root_body].reshape(3, 3)
        return free_joint_wrench(d.qfrc_inverse[v : v + 6], r, d.subtree_com[kin.root_body])

    dyn.target = target
    return est


def with_true_base_accelerations(est: ContactForceEstimator, rec: dict) -> ContactForceEstimator:
    """``est`` (``core="python"``) whose inverse dynamics differentiates as usual but
    then takes the base's angular and linear acceleration (``rec["qacc"]``'s free-joint
    entries) from the simulator: what the gyro's differentiation and the IMU lever arm
    cost. The linear one goes in as specific force in the base frame, then through the
    estimator's own orientation (its world may differ in yaw and, slightly, in tilt)."""
    dyn = _python_dynamics(est)
    kin, d, v, own = dyn.kin, dyn.data, dyn.kin.root_dofadr, dyn.target
    a, g = kin.root_qposadr, np.array(dyn.model.opt.gravity)
    k = iter(range(len(rec["t_s"])))
    r_true = np.empty(9)

    def target(*args) -> np.ndarray:
        i = next(k)
        own(*args)
        mujoco.mju_quat2Mat(r_true, rec["qpos"][i][a + 3 : a + 7])
        r_est = d.xmat[kin.root_body].reshape(3, 3)
        specific = r_true.reshape(3, 3).T @ (rec["qacc"][i][v : v + 3] - g)  # base axes
        d.qacc[v : v + 3] = r_est @ specific + g
        d.qacc[v + 3 : v + 6] = rec["qacc"][i][v + 3 : v + 6]  # base axes already
        mujoco.mj_inverse(dyn.model, d)
        r = d.xmat[kin.root_body].reshape(3, 3)
        return free_joint_wrench(d.qfrc_inverse[v : v + 6], r, d.subtree_com[kin.root_body])

    dyn.target = target
    return est


def isolate(name: str, duration_s: float = DURATION_S) -> dict:
    """Figures for biped ``name`` (see the module docstring)."""
    b = BIPEDS[name]()
    robot = describe(b)
    rec = simulate(b, duration_s)
    mg, true = robot.weight_n, rec["corners"]
    floor = 100 * wrench_floor_n(true, robot.foot_points) / mg
    diff = np.diff(rec["qvel"], axis=0) / 1e-3
    res = {"floor": floor,
           "diff_vs_qacc": float(np.abs(diff - rec["qacc"][:-1]).max()
                                 / np.abs(rec["qacc"]).max())}  # fmt: skip
    plan, truth = {"contact_source": "plan"}, rec["true_contact"]
    for case, (over, inject, contact) in CASES.items():
        # the injections replace a Python object the compiled core does not call
        core = {"core": "python"} if inject is not None else {}
        cfg = EstimatorConfig.preset("effort-aware", **(plan if contact else over), **core)
        est = ContactForceEstimator(robot, cfg)
        if inject is not None:
            inject(est, rec)
        out = run(robot, rec, cfg, truth if contact else None, estimator=est)
        key = "raw" if case.startswith("unsmoothed") else "corners"
        rmse = 100 * float(np.sqrt(np.mean((out[key] - true) ** 2))) / mg
        agree = float(np.mean(np.all(out["contact"] == truth, axis=1)))
        res[case] = {"rmse": rmse, "over_floor": rmse / floor, "contacts": agree}
    return res


CASES = {  # name: (config overrides, injection, true contacts)
    "default": ({}, None, False),
    "no low-pass": ({"joint_acc_cutoff_hz": 0.0, "angular_acc_cutoff_hz": 0.0}, None, False),
    "true base accelerations": ({}, with_true_base_accelerations, False),
    "true accelerations": ({}, with_true_accelerations, False),
    "true accelerations, true contacts": ({}, with_true_accelerations, True),
    "unsmoothed corners of the same": ({}, with_true_accelerations, True),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default="docs/results")
    ap.add_argument("--duration", type=float, default=DURATION_S, help="scenario length [s]")
    args = ap.parse_args(argv)
    cmd = "python tests/estimator/humanoid_isolation.py" + (
        f" --duration {args.duration}" if args.duration != DURATION_S else ""
    )
    cases = tuple(CASES)
    lines = ["# Effort-aware on the synthetic bipeds: the error's sources", "",
             f"Command: `{cmd}`", "",
             "Corner RMSE in % of m g (x the wrench floor); contacts: agreement with the "
             "truth. `diff(qvel)` column: largest |(qvel[k+1] - qvel[k]) / dt - qacc[k]| "
             "over the largest |qacc|.", "",
             "| robot | floor | diff(qvel) vs qacc | " + " | ".join(cases) + " |",
             "|---|---|---|" + "---|" * len(cases)]  # fmt: skip
    for name in BIPEDS:
        r = isolate(name, args.duration)
        cells = [f"{r[c]['rmse']:.2f} ({r[c]['over_floor']:.2f}x), {100 * r[c]['contacts']:.2f}%"
                 for c in cases]  # fmt: skip
        lines.append(f"| {name} | {r['floor']:.2f} | {r['diff_vs_qacc']:.1e} | "
                     + " | ".join(cells) + " |")  # fmt: skip
        print(lines[-1])
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "humanoids_isolation.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {folder}/humanoids_isolation.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
