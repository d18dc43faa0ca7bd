"""Accuracy of every estimator variant on the scripted SURALP walk, against simulator truth.

    python -m estimator.tools.walk_accuracy [--out out/estimator] [--noise] [--variants paper,...]

Runs the paper's 10.1 s walk once (``suralp_env``; imported here only), feeds
every 1 kHz raw sample to each variant, and writes to ``--out``:

- ``estimator_accuracy.md`` / ``.json``: per variant, corner RMSE (N and % of m g),
  per-foot F_z RMSE, CoP RMSE of the stance foot in single support (mm), the
  largest corner error, constraint violations and the median update time; each
  over the whole walk and excluding the 50 ms after every true touchdown;
- ``fig4_5_<variant>.png``: estimated corner forces of each foot (the paper's Figs. 4-5);
- ``fig6_7_<variant>.png``: estimated against true, per corner (Figs. 6-7).

``--noise`` uses `SensorNoise.realistic()` on the IMU and encoders.
"""

from __future__ import annotations

import dataclasses
import json
import time
import warnings
from pathlib import Path

import numpy as np
from tqdm import tqdm

from estimator.config import EstimatorConfig
from estimator.pipeline import ContactForceEstimator
from estimator.robot import RobotDescription
from estimator.sample import Sample
from suralp_env.cli import command_line, parser, positive_int

TOUCHDOWN_EXCLUSION_S = 0.05

VARIANTS: dict[str, tuple[str, dict]] = {
    "paper": ("paper", {}),
    "paper-uncorrected": (
        "paper",
        dict(
            literal_cost=True, paper_cop_sign=True, symmetric_cop_box=True, swing_as_equalities=True
        ),
    ),  # fmt: skip
    "paper+unbiased-qp2": ("paper", dict(qp2_mode="exact")),
    "paper+cwc": ("paper", dict(qp1_constraints="cwc")),
    "paper+com-share": ("paper", dict(ds_com_share_weight=0.1)),
    "pinv-baseline": ("paper", dict(method="pinv")),
    "full-dynamics": ("full-dynamics", {}),
    "full-dynamics+cwc": ("full-dynamics", dict(qp1_constraints="cwc")),
    "full-dynamics+est-contacts": ("full-dynamics", dict(contact_source="estimated")),
    "effort-aware": ("effort-aware", {}),
    "effort-aware/noiseless-efforts": ("effort-aware", dict(_efforts="true")),
    "effort-aware/planned-contacts": ("effort-aware", dict(contact_source="plan")),
}
"""Evaluated variants: name -> (preset, config overrides). ``_efforts="true"`` feeds the
true actuator torques instead of the env's motor-current reading."""

DESCRIPTIONS = {
    "paper": "the paper's pipeline, corrected maths (factor 2, CoP sign, hull, swing dropped)",
    "paper-uncorrected": "the paper taken literally: (13) without 2, (14) sign, box (9), "
    "swing zeroed by equalities",
    "paper+unbiased-qp2": "paper, QP 2 reproducing F_z and the CoP exactly (item 7)",
    "paper+cwc": "paper, full contact wrench cone instead of pyramid + CoP box",
    "paper+com-share": "paper, DS load split drawn toward the CoM's position between the "
    "feet (the paper's suggestion; weight 0.1)",
    "pinv-baseline": "pseudo-inverse of ref. [18]: both stages unconstrained",
    "full-dynamics": "floating-base inverse dynamics (leg inertia, H_dot), W = 1e-4 I, exact QP 2",
    "full-dynamics+cwc": "full-dynamics with the contact wrench cone",
    "full-dynamics+est-contacts": "full-dynamics with estimated contacts (contact.py)",
    "effort-aware": "full dynamics + the stance legs' joint-effort rows, estimated contacts, "
    "realistic effort reading (3% gain, 2 N m Coulomb, 1 N m noise)",
    "effort-aware/noiseless-efforts": "the same fed the true actuator torques",
    "effort-aware/planned-contacts": "effort-aware with the planned schedule",
}


def run_variant(
    robot: RobotDescription, cfg: EstimatorConfig, rec, contact=None, efforts=None
) -> dict:
    """Run ``cfg`` over every sample of a `WalkRecord`; stacked outputs.

    Args:
        contact: (n, 2) bool contact flags to use; default the planned schedule.
        efforts: (n, 12) joint efforts to feed [N*m]; default the env's reading
            (``sensors["joint_effort"]``, through its `EffortModel`).

    Returns:
        dict of corner (n, 2k) smoothed, corner_raw (n, 2k), cop (n, 4), found (n,),
        neg_force (n,) bool, cop_outside (n,) bool, update_us (n,).
    """
    s = rec.sensors
    n = len(s["t_s"])
    contact = rec.planned_contact if contact is None else contact
    efforts = s["joint_effort"] if efforts is None else efforts
    dt = float(rec.t_s[1] - rec.t_s[0])
    est = ContactForceEstimator(robot, cfg)
    k2 = sum(robot.corner_counts)
    out = {
        "corner": np.zeros((n, k2)),
        "corner_raw": np.zeros((n, k2)),
        "cop": np.zeros((n, 4)),
        "found": np.zeros(n, dtype=bool),
        "neg_force": np.zeros(n, dtype=bool),
        "cop_outside": np.zeros(n, dtype=bool),
        "update_us": np.zeros(n),
        "contact_used": np.zeros((n, 2), dtype=bool),
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(n):
            e = est.update(
                Sample(
                    accelerometer=s["accelerometer"][i],
                    gyro=s["gyro"][i],
                    joint_pos=s["joint_pos"][i],
                    joint_vel=s["joint_vel"][i],
                    joint_effort=efforts[i],
                    contact=contact[i],
                    dt_s=dt,
                )
            )
            out["corner"][i] = e.corner_forces_smoothed
            out["corner_raw"][i] = e.corner_forces
            out["cop"][i] = e.cop_in_foot
            out["found"][i] = e.found
            v = e.violated_constraints
            out["neg_force"][i] = any(">=0" in c for c in v)
            out["cop_outside"][i] = any("hull" in c or "cop" in c for c in v)
            out["update_us"][i] = e.update_time_us
            out["contact_used"][i] = e.contact
    return out


def after_touchdown_mask(true_contact: np.ndarray, dt_s: float) -> np.ndarray:
    """(n,) True within `TOUCHDOWN_EXCLUSION_S` after any foot's true touchdown."""
    n = len(true_contact)
    mask = np.zeros(n, dtype=bool)
    m = int(round(TOUCHDOWN_EXCLUSION_S / dt_s))
    on = np.diff(true_contact.astype(np.int8), axis=0) == 1
    for row in np.flatnonzero(on.any(axis=1)) + 1:
        mask[row : row + m] = True
    return mask


def accuracy(out: dict, rec, mg: float) -> dict[str, float]:
    """Figures of one variant's outputs against the truth of ``rec``."""
    true = rec.truth["corner_forces"]
    dt = float(rec.t_s[1] - rec.t_s[0])
    keep = ~after_touchdown_mask(rec.true_contact, dt)
    k = true.shape[1] // 2
    phase = rec.planned_phase
    stance = np.where(phase == 1, 1, 0)
    rows = np.arange(len(phase))
    fz_true = true.reshape(-1, 2, k).sum(axis=2)
    ss = (phase != 0) & (fz_true[rows, stance] > 20.0)
    cop_t = rec.truth["cop_in_foot"].reshape(-1, 2, 2)[rows, stance]
    cop_e = out["cop"].reshape(-1, 2, 2)[rows, stance]

    def rms(x):
        return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")

    res: dict[str, float] = {}
    for tag, sel in (("all", np.ones_like(keep)), ("excl_td", keep)):
        err = out["corner"][sel] - true[sel]
        fz = out["corner"][sel].reshape(-1, 2, k).sum(axis=2) - fz_true[sel]
        res[f"corner_rmse_n_{tag}"] = rms(err)
        res[f"corner_rmse_pct_mg_{tag}"] = 100 * rms(err) / mg
        res[f"corner_raw_rmse_n_{tag}"] = rms(out["corner_raw"][sel] - true[sel])
        res[f"fz_rmse_right_n_{tag}"] = rms(fz[:, 0])
        res[f"fz_rmse_left_n_{tag}"] = rms(fz[:, 1])
        res[f"cop_rmse_ss_mm_{tag}"] = 1e3 * rms(cop_e[sel & ss] - cop_t[sel & ss])
        res[f"max_corner_error_n_{tag}"] = float(np.abs(err).max())
    ds = phase == 0
    res["corner_rmse_n_ds"] = rms(out["corner"][ds] - true[ds])
    res["corner_rmse_n_ss"] = rms(out["corner"][~ds] - true[~ds])
    res["share_negative_force"] = float(out["neg_force"].mean())
    res["share_cop_outside_hull"] = float(out["cop_outside"].mean())
    res["share_not_found"] = float(1 - out["found"].mean())
    res["median_update_us"] = float(np.median(out["update_us"]))
    return res


def plot_figures(rec, out: dict, name: str, folder: Path, tag: str = "") -> None:
    """Figs. 4-5 (estimates per foot) and 6-7 (estimate vs truth per corner).

    Both use `corner_force_ylim` of the truth, as the truth figure of
    `suralp_env.tools.walk` does, and shade the contact phases the variant used
    (the plan, or its own estimated contacts), named in a legend off the data.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from suralp_env.plotting import (
        corner_force_ylim,
        phase_bands,
        phase_legend_handles,
        phases_from_contact,
    )

    t = rec.t_s
    est, true = out["corner"], rec.truth["corner_forces"]
    planned = np.array_equal(out["contact_used"], rec.planned_contact)
    phases = rec.planned_phase if planned else phases_from_contact(out["contact_used"])
    source = "planned" if planned else "estimated"
    ylim = corner_force_ylim(true, est)
    k = est.shape[1] // 2
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True, sharey=True, layout="constrained")
    for foot, ax in enumerate(axes):
        codes = phase_bands(ax, t, phases)
        for c in range(k):
            ax.plot(t, est[:, foot * k + c], lw=0.8, label=f"corner {'RL'[foot]}{c + 1}")
        ax.set_ylabel(f"{('right', 'left')[foot]} foot, estimated [N]")
        ax.set_ylim(*ylim)
        ax.legend(handles=ax.get_legend_handles_labels()[0], fontsize=7, ncol=1,
                  loc="upper left", bbox_to_anchor=(1.01, 1.0))  # fmt: skip
    fig.legend(handles=phase_legend_handles(codes, source), loc="outside lower center",
               ncol=4, fontsize=7, frameon=False)  # fmt: skip
    axes[1].set_xlabel("time [s]")
    fig.suptitle(f"Estimated corner normal forces, {name} (cf. the paper's Figs. 4-5)")
    fig.savefig(folder / f"fig4_5_{name}{tag}.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(k, 2, figsize=(11, 1.9 * k + 1.4), sharex=True, sharey=True,
                             layout="constrained")  # fmt: skip
    for foot in range(2):
        for c in range(k):
            ax = axes[c, foot]
            codes = phase_bands(ax, t, phases)
            ax.plot(t, true[:, foot * k + c], lw=0.7, color="0.35", label="true")
            ax.plot(t, est[:, foot * k + c], lw=0.7, color="tab:blue", label="estimated")
            ax.set_title(f"corner {'RL'[foot]}{c + 1} ({('right', 'left')[foot]} foot)",
                         fontsize=8)  # fmt: skip
            ax.set_ylim(*ylim)
        axes[-1, foot].set_xlabel("time [s]")
    for c in range(k):
        axes[c, 0].set_ylabel("N")
    lines = axes[0, 0].get_legend_handles_labels()[0]
    fig.legend(handles=lines + phase_legend_handles(codes, source), loc="outside lower center",
               ncol=6, fontsize=7, frameon=False)  # fmt: skip
    fig.suptitle(f"Estimated vs true corner forces, {name} (cf. the paper's Figs. 6-7)")
    fig.savefig(folder / f"fig6_7_{name}{tag}.png", dpi=110)
    plt.close(fig)


def markdown_table(results: dict[str, dict], command: str, header: str) -> str:
    cols = [
        ("corner RMSE [N]", "corner_rmse_n_all"),
        ("[% mg]", "corner_rmse_pct_mg_all"),
        ("excl. TD [% mg]", "corner_rmse_pct_mg_excl_td"),
        ("SS / DS [N]", None),
        ("F_z R / L [N]", None),
        ("CoP SS [mm]", "cop_rmse_ss_mm_all"),
        ("CoP SS excl. TD [mm]", "cop_rmse_ss_mm_excl_td"),
        ("max err [N]", "max_corner_error_n_all"),
        ("f<0 / CoP out", None),
        ("us/sample", "median_update_us"),
    ]
    lines = [header, "", f"Command: `{command}`", "",
             "| variant | " + " | ".join(c for c, _ in cols) + " |",
             "|---|" + "---|" * len(cols)]  # fmt: skip
    for name, r in results.items():
        cells = []
        for label, key in cols:
            if key is not None:
                cells.append(f"{r[key]:.1f}" if "pct" not in key else f"{r[key]:.2f}")
            elif label.startswith("SS"):
                cells.append(f"{r['corner_rmse_n_ss']:.0f} / {r['corner_rmse_n_ds']:.0f}")
            elif label.startswith("F_z"):
                cells.append(f"{r['fz_rmse_right_n_all']:.0f} / {r['fz_rmse_left_n_all']:.0f}")
            else:
                cells.append(f"{100 * r['share_negative_force']:.1f}% / "
                             f"{100 * r['share_cop_outside_hull']:.1f}%")  # fmt: skip
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Variants:", ""]
    lines += [f"- `{n}`: {DESCRIPTIONS.get(n, '')}" for n in results]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = parser("estimator.tools.walk_accuracy", __doc__)
    ap.add_argument(
        "--out",
        default="out/estimator",
        help="folder for the tables and figures (docs/results: the committed ones)",
    )
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated names")
    ap.add_argument("--noise", action="store_true", help="realistic IMU and encoder noise")
    ap.add_argument("--seed", type=int, default=0, help="the walk's reset seed")
    ap.add_argument("--plots", default="paper,full-dynamics,effort-aware", help="variants to plot")
    ap.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        help="shorter walk, env steps of 10 ms (default: the whole 10.1 s)",
    )
    args = ap.parse_args(argv)
    import suralp_env
    from suralp_env.rollout import record_walk
    from wrappers.suralp import suralp_robot

    names = [v for v in args.variants.split(",") if v]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        ap.error(f"unknown variants {unknown}; choose from {list(VARIANTS)}")
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    kw = {"sensor_noise": suralp_env.SensorNoise.realistic()} if args.noise else {}
    if args.max_steps:
        kw["max_episode_steps"] = args.max_steps
    rec = record_walk(seed=args.seed, progress=True, **kw)
    env = rec.env
    robot = suralp_robot(env)
    mg = env.physics.total_mass * float(np.linalg.norm(env.physics.gravity))
    tag = "_noise" if args.noise else ""
    results = {}
    for name in tqdm(names, desc="variants", unit="variant"):
        preset, overrides = VARIANTS[name]
        overrides = dict(overrides)
        efforts = rec.truth["joint_effort"] if overrides.pop("_efforts", "") == "true" else None
        cfg = dataclasses.replace(EstimatorConfig.preset(preset), **overrides)
        t0 = time.perf_counter()
        out = run_variant(robot, cfg, rec, efforts=efforts)
        results[name] = accuracy(out, rec, mg)
        tqdm.write(f"{name:22s} corner RMSE {results[name]['corner_rmse_pct_mg_all']:5.2f}% mg, "
              f"CoP SS {results[name]['cop_rmse_ss_mm_all']:5.1f} mm "
              f"({time.perf_counter() - t0:.1f} s)")  # fmt: skip
        if name in args.plots.split(","):
            plot_figures(rec, out, name, folder, tag)
    cmd = command_line("estimator.tools.walk_accuracy", argv)
    header = (f"# Estimator accuracy on the scripted SURALP walk"
              f"{' (realistic IMU/encoder noise)' if args.noise else ' (noiseless sensors)'}\n\n"
              f"Seed {args.seed}, {len(rec.t_s)} samples at 1 kHz, m g = {mg:.0f} N. "
              "Contact flags: the planned schedule unless the variant says otherwise. "
              "'excl. TD': without the 50 ms after each true touchdown.")  # fmt: skip
    (folder / f"estimator_accuracy{tag}.md").write_text(markdown_table(results, cmd, header))
    (folder / f"estimator_accuracy{tag}.json").write_text(json.dumps(results, indent=2))
    print(f"wrote {folder}/estimator_accuracy{tag}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
