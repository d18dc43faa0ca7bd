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
  before the Kalman smoother); with only the base's accelerations from the simulator
  (the differentiated gyro and the IMU lever arm's share); and with the true contacts
  alone (the differentiated accelerations kept).

Corner RMSE in % of m g and as a multiple of the wrench floor (``humanoid_table``).
Writes ``humanoids_isolation.md`` to ``--out``.

    python tests/estimator/humanoid_isolation.py --budget different-feet [--out ...]

instead says where in time one robot's error above its floor sits: per case, the
squared corner error minus the floor's, summed over windows around each true lift-off
and touchdown and over the rest of the scenario, in units of the floor's mean square
(the cells add up to ratio^2 - 1); writes ``humanoids_budget_<robot>.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimator_humanoids import BIPEDS, DURATION_S, SIDES, simulate  # noqa: E402
from humanoid_table import describe, floor_part_n, run, wrench_floor_n  # noqa: E402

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
    "true contacts": ({}, None, True),
    "true base accelerations": ({}, with_true_base_accelerations, False),
    "true accelerations": ({}, with_true_accelerations, False),
    "true accelerations, true contacts": ({}, with_true_accelerations, True),
    "unsmoothed corners of the same": ({}, with_true_accelerations, True),
}


WINDOWS_MS = ((-100, -20), (-20, 0), (0, 5), (5, 20), (20, 150))  # around each event
BUDGET_CASES = ("default", "true contacts", "true accelerations",
                "true accelerations, true contacts")  # fmt: skip


def budget(name: str, duration_s: float = DURATION_S) -> list[str]:
    """Markdown lines: where biped ``name``'s error above its floor sits (module
    docstring), for each of `BUDGET_CASES`."""
    b = BIPEDS[name]()
    robot = describe(b)
    rec = simulate(b, duration_s)
    true, truth = rec["corners"], rec["true_contact"]
    n, k = true.shape
    f2 = np.sum(floor_part_n(true, robot.foot_points) ** 2, axis=1)  # (T,) per sample
    unit = f2.sum()  # the floor's mean square, times n k
    events = [
        (int(t), i, "touchdown" if truth[t, i] else "lift-off")
        for i in (0, 1)
        for t in np.flatnonzero(np.diff(truth[:, i].astype(int))) + 1
    ]
    cols = [f"{SIDES[i]} {kind} at {t} ms, [{a}, {b_}) ms"
            for t, i, kind in events for a, b_ in WINDOWS_MS] + ["elsewhere"]  # fmt: skip
    lines = [
        f"# Where {name}'s effort-aware error above its wrench floor sits",
        "",
        f"Command: `python tests/estimator/humanoid_isolation.py --budget {name}`",
        "",
        "Per window: sum of (squared corner error - squared floor part) over its "
        "samples and corners, over the whole scenario's sum of squared floor parts; "
        "the cells and 1 add up to ratio^2. Windows are relative to each true "
        "lift-off / touchdown (a foot carrying > 1 N).",
        "",
        "| case | ratio | " + " | ".join(cols) + " |",
        "|---|---|" + "---|" * len(cols),
    ]
    for case in BUDGET_CASES:
        over, inject, contact = CASES[case]
        core = {"core": "python"} if inject is not None else {}
        cfg = EstimatorConfig.preset("effort-aware", **({"contact_source": "plan"} if contact
                                                        else over), **core)  # fmt: skip
        est = ContactForceEstimator(robot, cfg)
        if inject is not None:
            inject(est, rec)
        out = run(robot, rec, cfg, truth if contact else None, estimator=est)
        excess = np.sum((out["corners"] - true) ** 2, axis=1) - f2
        rest = np.ones(n, bool)
        cells = []
        for t, _, _ in events:
            for a, b_ in WINDOWS_MS:
                sl = slice(max(t + a, 0), min(t + b_, n))
                cells.append(excess[sl].sum() / unit)
                rest[sl] = False
        cells.append(excess[rest].sum() / unit)
        ratio = float(np.sqrt(1.0 + sum(cells)))
        lines.append(f"| {case} | {ratio:.2f}x | " + " | ".join(f"{c:+.3f}" for c in cells)
                     + " |")  # fmt: skip
        print(lines[-1])
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default="docs/results")
    ap.add_argument("--duration", type=float, default=DURATION_S, help="scenario length [s]")
    ap.add_argument("--budget", metavar="ROBOT", choices=sorted(BIPEDS),
                    help="where in time this robot's error above its floor sits")  # fmt: skip
    args = ap.parse_args(argv)
    if args.budget:
        folder = Path(args.out)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"humanoids_budget_{args.budget}.md"
        path.write_text("\n".join(budget(args.budget, args.duration)) + "\n")
        print(f"wrote {path}")
        return 0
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
