"""Estimation through trunk pushes: contact agreement and corner error, seeded walks.

    python -m estimator.tools.push_accuracy [--seeds 20] [--magnitudes 0,100,200,300,400]
        [--external-force-sigma N] [--out docs/results]

For each push magnitude and seed: the scripted walk with three pushes of that
magnitude (0.1 s each, one in each of the windows 1.5-3.3 s, 4.0-5.8 s and
6.5-8.3 s, so at any gait phase; any horizontal direction; drawn from the seed
and the magnitude) applied with `SuralpWalkEnv.schedule_pushes`, the default
realistic effort reading, the ``effort-aware`` preset (estimated contacts) with
the nominal model. Per walk, up to the fall (a walk that falls loses its last
0.5 s: tipping over the sole edge is outside any contact model):

- contact agreement: share of 1 kHz samples where both feet's estimated flags
  equal the truth (a foot carrying > 1 N);
- corner RMSE in % of m g over the same samples, and outside the pushes and the
  0.2 s after each ("quiet");
- the same agreement and RMSE over the whole episode, fall included.

Writes ``push_estimation.md`` / ``.json`` to ``--out``. ``--external-force-sigma``
overrides the preset's push-force prior (0: none), written as
``push_estimation_sigma<N>.md``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from estimator.config import EstimatorConfig
from estimator.tools.walk_accuracy import run_variant
from suralp_env.cli import parser, positive_int
from wrappers.suralp import suralp_robot

WINDOWS_S = ((1.5, 3.3), (4.0, 5.8), (6.5, 8.3))
PUSH_DURATION_S = 0.1
FALL_MARGIN_S = 0.5
SETTLE_S = 0.2
TARGETS = {"agreement_no_push": 0.995, "agreement_pushed": 0.99, "corner_pct_mg": 2.0}


def pushes_for(seed: int, magnitude_n: float) -> list[tuple[float, np.ndarray, float]]:
    """The walk's pushes: one per window, uniform start and direction."""
    if magnitude_n <= 0:
        return []
    rng = np.random.default_rng([seed, int(magnitude_n)])
    out = []
    for lo, hi in WINDOWS_S:
        ang = rng.uniform(0.0, 2 * np.pi)
        f = magnitude_n * np.array([np.cos(ang), np.sin(ang), 0.0])
        out.append((float(rng.uniform(lo, hi)), f, PUSH_DURATION_S))
    return out


def evaluate_walk(seed: int, magnitude_n: float, preset: str = "effort-aware", **overrides) -> dict:
    """Figures of one pushed walk (see the module docstring)."""
    from suralp_env.rollout import record_walk

    rec = record_walk(seed=seed, pushes=pushes_for(seed, magnitude_n))
    robot = suralp_robot(rec.env)
    mg = rec.env.physics.total_mass * float(np.linalg.norm(rec.env.physics.gravity))
    dt = float(rec.t_s[1] - rec.t_s[0])
    out = run_variant(robot, EstimatorConfig.preset(preset, **overrides), rec)
    n = len(rec.t_s)
    end = n - int(round(FALL_MARGIN_S / dt)) if rec.fell else n
    end = max(end, 1)
    agree = np.all(out["contact_used"] == rec.true_contact, axis=1)
    sq = np.mean((out["corner"] - rec.truth["corner_forces"]) ** 2, axis=1)  # per sample
    pushed = np.any(rec.truth["push_force"] != 0.0, axis=1)
    idx = np.arange(n)
    last = np.maximum.accumulate(np.where(pushed, idx, -(10**9)))
    quiet = idx - last > int(round(SETTLE_S / dt))
    q = quiet[:end]
    return {
        "seed": seed, "magnitude_n": magnitude_n, "fell": bool(rec.fell), "samples": n,
        "samples_to_fall": end,
        "agree_to_fall": int(agree[:end].sum()),
        "agree_all": int(agree.sum()),
        "sq_to_fall": float(sq[:end].sum()),
        "sq_all": float(sq.sum()),
        "sq_quiet": float(sq[:end][q].sum()), "n_quiet": int(q.sum()),
        "agreement_to_fall": float(agree[:end].mean()),
        "corner_pct_mg_to_fall": 100 * float(np.sqrt(sq[:end].mean())) / mg,
        "corner_pct_mg_all": 100 * float(np.sqrt(sq.mean())) / mg,
        "mg": mg,
    }  # fmt: skip


def summarize(rows: list[dict]) -> list[dict]:
    """Per magnitude: pooled figures over its walks (samples weighted), worst walk."""
    out = []
    for mag in sorted({r["magnitude_n"] for r in rows}):
        rs = [r for r in rows if r["magnitude_n"] == mag]
        mg = rs[0]["mg"]
        n_fall = sum(r["samples_to_fall"] for r in rs)
        n_all = sum(r["samples"] for r in rs)
        n_quiet = sum(r["n_quiet"] for r in rs)
        out.append({
            "magnitude_n": mag, "walks": len(rs), "falls": sum(r["fell"] for r in rs),
            "agreement_to_fall": sum(r["agree_to_fall"] for r in rs) / n_fall,
            "agreement_worst_walk": min(r["agreement_to_fall"] for r in rs),
            "agreement_all": sum(r["agree_all"] for r in rs) / n_all,
            "corner_pct_mg_to_fall": 100 * np.sqrt(sum(r["sq_to_fall"] for r in rs) / n_fall) / mg,
            "corner_pct_mg_worst_walk": max(r["corner_pct_mg_to_fall"] for r in rs),
            "corner_pct_mg_quiet": (100 * np.sqrt(sum(r["sq_quiet"] for r in rs) / n_quiet) / mg
                                    if n_quiet else float("nan")),
            "corner_pct_mg_all": 100 * np.sqrt(sum(r["sq_all"] for r in rs) / n_all) / mg,
        })  # fmt: skip
    return out


def table(summary: list[dict], command: str) -> str:
    lines = [
        "# Estimation through trunk pushes (effort-aware, estimated contacts)", "",
        f"Command: `{command}`", "",
        "Scripted walk, three pushes of the given magnitude per walk (0.1 s, one in each "
        "of 1.5-3.3 s, 4.0-5.8 s, 6.5-8.3 s: any gait phase; any horizontal direction), "
        "the default realistic effort reading, the nominal model. 'To the fall': every "
        "1 kHz sample except, in a walk that fell, its last 0.5 s. Agreement: both feet's "
        "estimated flags equal the truth (a foot carrying > 1 N), pooled over the walks' "
        "samples, and the worst walk. Corner RMSE in % of m g, pooled; 'quiet' leaves out "
        "each push and the 0.2 s after it. Targets: agreement >= 99.5% without pushes, "
        ">= 99% with; corner RMSE <= 2% of m g.", "",
        "| push [N] | walks | falls | agreement to the fall (worst walk) | agreement, "
        "fall included | corner RMSE to the fall (worst walk) [% m g] | quiet | fall "
        "included |",
        "|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for s in summary:
        lines.append(
            f"| {s['magnitude_n']:.0f} | {s['walks']} | {s['falls']} "
            f"| {100 * s['agreement_to_fall']:.2f}% ({100 * s['agreement_worst_walk']:.2f}%) "
            f"| {100 * s['agreement_all']:.2f}% "
            f"| {s['corner_pct_mg_to_fall']:.2f} ({s['corner_pct_mg_worst_walk']:.2f}) "
            f"| {s['corner_pct_mg_quiet']:.2f} | {s['corner_pct_mg_all']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = parser("estimator.tools.push_accuracy", __doc__)
    ap.add_argument("--seeds", type=positive_int, default=20, help="seeded walks per magnitude")
    ap.add_argument("--magnitudes", default="0,100,200,300,400", help="push magnitudes, N")
    ap.add_argument("--external-force-sigma", type=float, default=None,
                    help="push-force prior [N] instead of the preset's (0: none)")  # fmt: skip
    ap.add_argument("--out", default=None, help="folder for push_estimation.md / .json")
    args = ap.parse_args(argv)
    mags = [float(m) for m in args.magnitudes.split(",")]
    over = {}
    if args.external_force_sigma is not None:
        over["external_force_sigma_n"] = args.external_force_sigma
    rows = []
    for mag in mags:
        for seed in range(args.seeds):
            rows.append(evaluate_walk(seed, mag, **over))
            r = rows[-1]
            print(f"{mag:.0f} N seed {seed}: fell {r['fell']}, agreement "
                  f"{100 * r['agreement_to_fall']:.2f}%, corner "
                  f"{r['corner_pct_mg_to_fall']:.2f}% m g", flush=True)  # fmt: skip
    summary = summarize(rows)
    cmd = "python -m estimator.tools.push_accuracy"
    cmd += f" --seeds {args.seeds} --magnitudes {args.magnitudes}"
    name = "push_estimation"
    if over:
        cmd += f" --external-force-sigma {args.external_force_sigma:g}"
        name += f"_sigma{args.external_force_sigma:g}"
    text = table(summary, cmd)
    print(text)
    if args.out:
        folder = Path(args.out)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"{name}.md").write_text(text)
        (folder / f"{name}.json").write_text(
            json.dumps({"summary": summary, "walks": rows}, indent=1)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
