"""The estimator's error with a payload it is told of and one it is not.

    python -m wrappers.tools.payload_accuracy --episodes 5 --out docs/results/payload_accuracy.md

Scripted walks (zero action) of `SuralpWalkEstimatedForces-v0`, seeds 0..N-1, no
pushes, per preset: no payload; a payload the estimator does not know (its nominal
114 kg model, the default); the same payload given to it at every reset
(``estimator_knows_payload=True``). Corner RMSE in % of the true m g (payload
included), per-foot F_z RMSE and the stance CoP RMSE, mean +- std over episodes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from estimator import EstimatorConfig
from suralp_env.cli import command_line, parser, positive_int, user_errors
from wrappers.tools.rollout_accuracy import evaluate

CONDITIONS = (
    ("none", None, False),
    ("15 kg, unknown", (15.0, 15.0), False),
    ("15 kg, known", (15.0, 15.0), True),
    ("U(0, 20) kg, unknown", (0.0, 20.0), False),
    ("U(0, 20) kg, known", (0.0, 20.0), True),
)
KEYS = ("est_corner_rmse_pct_mg", "est_fz_rmse_right_n", "est_fz_rmse_left_n",
        "est_cop_rmse_ss_mm")  # fmt: skip


def run(episodes: int, presets: tuple[str, ...]) -> list[dict]:
    """One row per (preset, condition): the mean and std of `KEYS` over the episodes."""
    out = []
    for preset in presets:
        for name, payload, known in CONDITIONS:
            kw = {} if payload is None else {"payload_mass_range_kg": payload}
            rows = evaluate(episodes, preset, estimator_knows_payload=known, **kw)
            stats = {k: (float(np.mean([r[k] for r in rows])), float(np.std([r[k] for r in rows])))
                     for k in KEYS}  # fmt: skip
            out.append({"preset": preset, "payload": name, "falls": sum(r["fell"] for r in rows),
                        **stats})  # fmt: skip
            print(preset, name, {k: round(v[0], 3) for k, v in stats.items()}, flush=True)
    return out


def table(rows: list[dict], command: str, episodes: int) -> str:
    lines = [
        "# Estimator accuracy with a known and an unknown payload", "",
        f"Command: `{command}`", "",
        f"Scripted walk, no pushes, seeds 0-{episodes - 1}, the default realistic effort "
        "reading. Unknown: the estimator keeps the nominal 114 kg model (the default, as "
        "on a real robot). Known: `estimator_knows_payload=True` rebuilds its mass, CoM "
        "and inverse-dynamics model with the episode's payload at every reset. Mean +- std "
        "over episodes; % of the true m g (payload included).", "",
        "| preset | payload | corner RMSE [% m g] | F_z RMSE right / left [N] | CoP SS [mm] "
        "| falls |",
        "|---|---|---|---|---|---|",
    ]  # fmt: skip
    for r in rows:
        c, fr, fl, cop = (r[k] for k in KEYS)
        lines.append(
            f"| {r['preset']} | {r['payload']} | {c[0]:.2f} +- {c[1]:.2f} "
            f"| {fr[0]:.1f} / {fl[0]:.1f} | {cop[0]:.1f} | {r['falls']} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = parser("wrappers.tools.payload_accuracy", __doc__)
    ap.add_argument("--episodes", type=positive_int, default=5, help="seeded walks per case")
    ap.add_argument("--presets", default="paper,effort-aware", help="comma-separated presets")
    ap.add_argument("--out", default=None, help="also write the markdown table here")
    args = ap.parse_args(argv)
    with user_errors(ap):
        for preset in args.presets.split(","):
            EstimatorConfig.preset(preset)
    rows = run(args.episodes, tuple(args.presets.split(",")))
    cmd = command_line("wrappers.tools.payload_accuracy", argv)
    text = table(rows, cmd, args.episodes)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
