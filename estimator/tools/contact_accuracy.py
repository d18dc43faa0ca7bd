"""Contact-state estimation against the simulator's true contacts, over seeded walks.

    python -m estimator.tools.contact_accuracy [--seeds 3] [--out out/estimator]

For each seed, the scripted walk without pushes and with random trunk pushes
(which make the real contacts leave the plan), with the default realistic
joint-effort model. Compares, at 1 kHz, the planned schedule and the estimated
contacts (`contact.py`, inside the ``effort-aware`` preset) with the true ones
(a foot carrying > 1 N): agreement, touchdown detection delay; and the corner
RMSE of ``effort-aware`` and ``full-dynamics`` with planned vs estimated contacts.
Writes ``contact_estimation.md`` / ``.json``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from estimator.config import EstimatorConfig
from estimator.tools.walk_accuracy import accuracy, run_variant
from suralp_env.cli import command_line, parser, positive_int
from wrappers.suralp import suralp_robot

PUSHES = dict(push_force_range_n=(200.0, 350.0), push_interval_s=(1.5, 3.0))


def touchdown_delays_ms(true: np.ndarray, est: np.ndarray, dt_s: float) -> np.ndarray:
    """Delay (ms, + late) of the nearest estimated touchdown within 60 ms of each true one."""
    out = []
    win = int(round(0.06 / dt_s))
    for foot in range(2):
        td = np.flatnonzero(np.diff(true[:, foot].astype(np.int8)) == 1) + 1
        det = np.flatnonzero(np.diff(est[:, foot].astype(np.int8)) == 1) + 1
        for t in td:
            near = det[np.abs(det - t) <= win]
            out.append(np.nan if near.size == 0 else near[np.argmin(np.abs(near - t))] - t)
    return np.asarray(out, dtype=float) * dt_s * 1e3


def evaluate_seed(seed: int, pushes: bool) -> dict:
    from suralp_env.rollout import record_walk

    rec = record_walk(seed=seed, **(PUSHES if pushes else {}))
    robot = suralp_robot(rec.env)
    mg = rec.env.physics.total_mass * float(np.linalg.norm(rec.env.physics.gravity))
    dt = float(rec.t_s[1] - rec.t_s[0])
    true = rec.true_contact
    row: dict = {"seed": seed, "pushes": pushes, "fell": rec.fell, "samples": len(rec.t_s)}
    for name in ("effort-aware", "full-dynamics"):
        for source in ("plan", "estimated"):
            cfg = dataclasses.replace(EstimatorConfig.preset(name), contact_source=source)
            out = run_variant(robot, cfg, rec)
            acc = accuracy(out, rec, mg)
            row[f"{name}/{source}/corner_pct_mg"] = acc["corner_rmse_pct_mg_all"]
            if name == "effort-aware":
                used = out["contact_used"]
                row[f"{source}/agreement"] = float(np.mean(np.all(used == true, axis=1)))
                d = touchdown_delays_ms(true, used, dt)
                row[f"{source}/td_delay_median_ms"] = float(np.nanmedian(np.abs(d)))
                row[f"{source}/td_delay_max_ms"] = float(np.nanmax(np.abs(d)))
                row[f"{source}/td_missed"] = int(np.isnan(d).sum())
    return row


def table(rows: list[dict], command: str) -> str:
    lines = [
        "# Contact-state estimation against the true contacts", "",
        f"Command: `{command}`", "",
        "Default realistic effort model (3% gain, 2 N m Coulomb, 0.5 N m s/rad viscous, "
        "1 N m noise); pushes U(200, 350) N for 0.1 s every 1.5-3 s. Agreement: share of "
        "1 kHz samples where both feet's flags equal the truth (foot carries > 1 N). "
        "Touchdown delay: |estimated - true| of each touchdown (the plan: ~23 ms early "
        "touchdowns). Corner RMSE in % of m g.", "",
        "| seed | pushes | fell | agreement plan / est. | TD delay median plan / est. [ms] "
        "| TD delay max est. [ms] | effort-aware plan / est. | full-dynamics plan / est. |",
        "|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for r in rows:
        lines.append(
            f"| {r['seed']} | {'yes' if r['pushes'] else 'no'} | {'yes' if r['fell'] else 'no'} "
            f"| {100 * r['plan/agreement']:.2f}% / {100 * r['estimated/agreement']:.2f}% "
            f"| {r['plan/td_delay_median_ms']:.0f} / {r['estimated/td_delay_median_ms']:.0f} "
            f"| {r['estimated/td_delay_max_ms']:.0f} "
            f"| {r['effort-aware/plan/corner_pct_mg']:.2f} / "
            f"{r['effort-aware/estimated/corner_pct_mg']:.2f} "
            f"| {r['full-dynamics/plan/corner_pct_mg']:.2f} / "
            f"{r['full-dynamics/estimated/corner_pct_mg']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = parser("estimator.tools.contact_accuracy", __doc__)
    ap.add_argument("--seeds", type=positive_int, default=3, help="walks with and without pushes")
    ap.add_argument("--out", default="out/estimator",
                    help="folder for the table (docs/results: the committed one)")  # fmt: skip
    args = ap.parse_args(argv)
    rows = []
    runs = [(pushes, seed) for pushes in (False, True) for seed in range(args.seeds)]
    for pushes, seed in tqdm(runs, desc="walks", unit="walk"):
        rows.append(evaluate_seed(seed, pushes))
        r = rows[-1]
        tqdm.write(f"seed {seed} pushes {pushes}: agreement {r['estimated/agreement']:.4f} "
                   f"(plan {r['plan/agreement']:.4f}), effort-aware "
                   f"{r['effort-aware/estimated/corner_pct_mg']:.2f}% mg")  # fmt: skip
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    cmd = command_line("estimator.tools.contact_accuracy", argv)
    (folder / "contact_estimation.md").write_text(table(rows, cmd))
    (folder / "contact_estimation.json").write_text(json.dumps(rows, indent=2))
    print(f"wrote {folder}/contact_estimation.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
