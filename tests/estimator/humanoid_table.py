"""The estimator on the synthetic bipeds of ``estimator_humanoids.py``: a table.

    python tests/estimator/humanoid_table.py [--out docs/results] [--duration 6.0]

Per robot: the scenario (standing, sway, weight shift, right foot lifted and put back)
at 1 kHz with corner-sphere truth, then ``paper``, ``full-dynamics`` (planned contacts)
and ``effort-aware`` (true joint torques; estimated contacts, and the true contacts)
through the public ``estimator`` API. Reported: corner RMSE (smoothed corners against
``mj_contactForce``, all corners and samples) in % of m g, the wrench floor (the RMS
part of the true corner forces that no foot wrench determines: each foot's forces
minus their projection onto what its (F_z, M_x, M_y) fixes), effort-aware / floor,
and how often the contact flags used agree with the truth (a foot carrying > 1 N).
Writes ``humanoids.md`` and ``humanoids.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimator_humanoids import BIPEDS, DURATION_S, Biped, simulate  # noqa: E402

from estimator import ContactForceEstimator, EstimatorConfig, RobotDescription, Sample  # noqa: E402

VARIANTS = {
    "paper": ("paper", {}),
    "full-dynamics": ("full-dynamics", {}),
    "effort-aware": ("effort-aware", {}),
    "effort-aware/true-contacts": ("effort-aware", {"contact_source": "plan", "_truth": True}),
}


def describe(b: Biped, friction: float = 1.0) -> RobotDescription:
    """The estimator's description of ``b``, from its model (free joint found)."""
    return RobotDescription.from_mujoco(
        b.model, joint_names=b.joint_names, imu_site=b.imu_site, foot_sites=b.foot_frames,
        contact_points_in_foot=b.corners, friction=friction, fixed_joints=b.fixed_joints,
    )  # fmt: skip


def run(robot: RobotDescription, rec: dict, cfg: EstimatorConfig, contact=None,
        estimator: ContactForceEstimator | None = None) -> dict:  # fmt: skip
    """Stacked outputs: ``corners`` (T, n_right + n_left) smoothed and ``raw`` unsmoothed
    [N], ``contact`` (T,2), ``found`` (T,);
    ``estimator`` (built from ``robot`` and ``cfg``) if given, else a new one."""
    est = estimator if estimator is not None else ContactForceEstimator(robot, cfg)
    contact = rec["planned"] if contact is None else contact
    n, k = len(rec["t_s"]), sum(robot.corner_counts)
    out = {"corners": np.zeros((n, k)), "contact": np.zeros((n, 2), bool),
           "found": np.zeros(n, bool), "raw": np.zeros((n, k))}  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(n):
            e = est.update(Sample(
                accelerometer=rec["accelerometer"][i], gyro=rec["gyro"][i],
                joint_pos=rec["joint_pos"][i], joint_vel=rec["joint_vel"][i],
                joint_effort=rec["joint_effort"][i], contact=contact[i], dt_s=1e-3,
            ))  # fmt: skip
            out["corners"][i] = e.corner_forces_smoothed
            out["raw"][i] = e.corner_forces
            out["contact"][i] = e.contact
            out["found"][i] = e.found
    return out


def floor_part_n(corners_true: np.ndarray, points) -> np.ndarray:
    """The part (T, n_r + n_l) [N] of ``corners_true`` (T, n_r + n_l) that no foot wrench
    determines: each foot's forces minus their projection onto what its (F_z, M_x, M_y)
    fixes (``points``: the (n_i, 2) arrays of [right, left], foot frames)."""
    parts, k0 = [], 0
    for i in (0, 1):
        n = len(points[i])
        a = np.vstack([np.ones(n), points[i].T])  # (3, n): F_z, M_x, M_y rows
        proj = a.T @ np.linalg.solve(a @ a.T, a)
        parts.append(corners_true[:, k0 : k0 + n] @ (np.eye(n) - proj).T)
        k0 += n
    return np.concatenate(parts, axis=1)


def wrench_floor_n(corners_true: np.ndarray, points) -> float:
    """RMS [N] over samples and corners of `floor_part_n`: the wrench floor."""
    return float(np.sqrt(np.mean(floor_part_n(corners_true, points) ** 2)))


def evaluate(name: str, duration_s: float = DURATION_S, variants=None) -> dict:
    """Every variant on biped ``name``; a dict of figures."""
    b = BIPEDS[name]()
    robot = describe(b)
    rec = simulate(b, duration_s)
    mg = robot.weight_n
    true = rec["corners"]
    res = {"mass_kg": robot.mass, "samples": len(rec["t_s"]),
           "floor_pct_mg": 100 * wrench_floor_n(true, robot.foot_points) / mg,
           "plan_agreement": float(np.mean(np.all(rec["planned"] == rec["true_contact"], 1))),
           "single_support_ms": int((~rec["true_contact"][:, 0]).sum())}  # fmt: skip
    for v in variants or VARIANTS:
        preset, over = VARIANTS[v]
        over = dict(over)
        contact = rec["true_contact"] if over.pop("_truth", False) else None
        t0 = time.perf_counter()
        out = run(robot, rec, EstimatorConfig.preset(preset, **over), contact)
        err = out["corners"] - true
        res[v] = {
            "corner_rmse_pct_mg": 100 * float(np.sqrt(np.mean(err**2))) / mg,
            "contact_agreement": float(np.mean(np.all(out["contact"] == rec["true_contact"], 1))),
            "not_found": int((~out["found"]).sum()),
            "us_per_sample": 1e6 * (time.perf_counter() - t0) / len(rec["t_s"]),
        }
    if "effort-aware" in res:
        res["effort_aware_over_floor"] = (
            res["effort-aware"]["corner_rmse_pct_mg"] / res["floor_pct_mg"]
        )
    return res


def markdown(results: dict, command: str) -> str:
    lines = [f"# The estimator on {len(results)} synthetic bipeds unlike SURALP", "",
             f"Command: `{command}`", "",
             "Scenario at 1 kHz: standing, a lateral sway (and a waist twist), a weight shift "
             "onto the left foot, the right foot lifted for ~0.95 s and put back. Corner RMSE: "
             "smoothed corner forces against `mj_contactForce` on the corner spheres, all "
             "corners and samples, % of m g. Floor: the part of the true corner forces no "
             "foot wrench determines. Contacts: share of samples whose flags equal the truth "
             "(a foot carrying > 1 N). `effort-aware` gets the true joint torques.", "",
             "| robot | mass [kg] | floor [% mg] | paper | full-dynamics | effort-aware "
             "| effort-aware / floor | effort-aware, true contacts | contacts: estimated / plan |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, r in results.items():
        ea = r["effort-aware"]
        lines.append(
            f"| {name} | {r['mass_kg']:.1f} | {r['floor_pct_mg']:.2f} "
            f"| {r['paper']['corner_rmse_pct_mg']:.2f} "
            f"| {r['full-dynamics']['corner_rmse_pct_mg']:.2f} | {ea['corner_rmse_pct_mg']:.2f} "
            f"| {r['effort_aware_over_floor']:.2f} "
            f"| {r['effort-aware/true-contacts']['corner_rmse_pct_mg']:.2f} "
            f"| {100 * ea['contact_agreement']:.2f}% / {100 * r['plan_agreement']:.2f}% |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default="docs/results")
    ap.add_argument("--duration", type=float, default=DURATION_S, help="scenario length [s]")
    args = ap.parse_args(argv)
    results = {}
    for name in BIPEDS:
        t0 = time.perf_counter()
        results[name] = r = evaluate(name, args.duration)
        print(f"{name:16s} floor {r['floor_pct_mg']:.2f}% mg, effort-aware "
              f"{r['effort-aware']['corner_rmse_pct_mg']:.2f}% "
              f"({r['effort_aware_over_floor']:.2f}x), contacts "
              f"{100 * r['effort-aware']['contact_agreement']:.2f}% "
              f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    cmd = "python tests/estimator/humanoid_table.py" + (
        f" --duration {args.duration}" if args.duration != DURATION_S else ""
    )
    (folder / "humanoids.md").write_text(markdown(results, cmd))
    (folder / "humanoids.json").write_text(json.dumps(results, indent=2))
    print(f"wrote {folder}/humanoids.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
