"""The comparison's report: per-condition tables, the paired table, the curves.

`results_table` and `paired_table` are Markdown built from `training.grid`
results and the scripted walker's rows; `plot_curves` draws every run's
selection evaluations; `best_runs` picks each condition's seed for its video.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from training.config import FEEDBACKS
from training.envs import TEST_SEED


def _mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and sample std of the finite values (NaN where there are too few)."""
    v = np.array(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan")


def _fmt(mean: float, std: float, digits: int = 2, scale: float = 1.0) -> str:
    """``mean +- std`` scaled, ``n/a`` for NaN, the std left out where it is NaN."""
    if not np.isfinite(mean):
        return "n/a"
    s = f"{mean * scale:.{digits}f}"
    return s + (f" +- {std * scale:.{digits}f}" if np.isfinite(std) else "")


TABLE_COLUMNS = (
    ("return", "test return", 1, 1.0),
    ("fell", "fall rate %", 1, 100.0),
    ("distance_m", "distance m", 3, 1.0),
    ("velocity_rmse_mps", "velocity RMSE m/s", 3, 1.0),
    ("est_corner_rmse_n", "estimator corner RMSE N", 1, 1.0),
    ("est_cop_rmse_ss_mm", "estimator CoP RMSE mm", 1, 1.0),
    ("est_corner_rmse_quiet_n", "estimator corner RMSE outside pushes and falls N", 1, 1.0),
)
"""Columns of the tables: (episode key, header, decimals, scale: 100 turns a share into %)."""


def frames_per_s(result: dict[str, Any]) -> float:
    """A run's training env frames/s (its ``train_time.txt``, selection evaluations included)."""
    for line in result.get("train_time", "").splitlines():
        name, _, value = line.partition(" ")
        if name == "frames_per_s":
            return float(value)
    return float("nan")


def results_table(
    results: list[dict[str, Any]], baseline: dict[str, float], test_episodes: int, pushes: int
) -> str:
    """Markdown: per-condition mean +- std over seeds, the zero-action row, per-run rows."""
    head = (
        "| condition | seeds | "
        + " | ".join(c[1] for c in TABLE_COLUMNS)
        + " | seeds below zero-action fall rate | training frames/s |"
    )
    sep = "|---|---|" + "---|" * len(TABLE_COLUMNS) + "---|---|"
    lines = [
        f"Deterministic policies, {test_episodes} seeded test episodes each (seeds "
        f"{TEST_SEED}..{TEST_SEED + test_episodes - 1}, the same for every policy; "
        f"{pushes} push(es) each); "
        "mean +- sample std over training seeds.",
        "",
        head,
        sep,
    ]
    for fb in FEEDBACKS:
        runs = [r for r in results if r["feedback"] == fb]
        if not runs:
            continue
        cells = []
        for key, _name, digits, scale in TABLE_COLUMNS:
            cells.append(_fmt(*_mean_std([r["summary"][key] for r in runs]), digits, scale))
        better = sum(r["summary"]["fell"] < baseline["fell"] for r in runs)
        fps = _fmt(*_mean_std([frames_per_s(r) for r in runs]), 0)
        lines.append(
            f"| {fb} | {len(runs)} | " + " | ".join(cells) + f" | {better}/{len(runs)} | {fps} |"
        )
    cells = [_fmt(baseline[k], float("nan"), d, s) for k, _n, d, s in TABLE_COLUMNS]
    lines.append("| zero action (scripted walker) | - | " + " | ".join(cells) + " | - | - |")
    lines += ["", "| run | " + " | ".join(c[1] for c in TABLE_COLUMNS) + " |"]
    lines.append("|---|" + "---|" * len(TABLE_COLUMNS))
    for r in results:
        cells = [_fmt(r["summary"][k], float("nan"), d, s) for k, _n, d, s in TABLE_COLUMNS]
        lines.append(f"| {r['feedback']} s{r['seed']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def paired_table(results: list[dict[str, Any]], base_rows: list[dict[str, float]]) -> str:
    """Markdown: each condition against the scripted walker on the same test episodes.

    Per condition, over all its seeds' episodes: the mean change in fall rate and
    in return (policy minus zero action on the same seeded episode) with its
    standard error (episodes taken as independent: seed-to-seed spread is in the
    main table), and the discordant pairs (the policy fell where the walker did not
    / the walker fell where the policy did not).
    """
    base_fell = np.array([r["fell"] for r in base_rows], dtype=float)
    base_ret = np.array([r["return"] for r in base_rows], dtype=float)
    lines = [
        "Against the scripted walker, episode by episode (same seeds; mean +- standard error "
        "over all seeds' episodes):",
        "",
        "| condition | episodes | fall rate change, points | return change "
        "| policy fell, walker did not | walker fell, policy did not |",
        "|---|---|---|---|---|---|",
    ]
    for fb in FEEDBACKS:
        runs = [r for r in results if r["feedback"] == fb]
        if not runs:
            continue
        d_fell, d_ret = [], []
        for r in runs:
            eps = r["episodes"][: len(base_rows)]
            d_fell.append(np.array([e["fell"] for e in eps], dtype=float) - base_fell[: len(eps)])
            d_ret.append(np.array([e["return"] for e in eps], dtype=float) - base_ret[: len(eps)])
        df, dr = np.concatenate(d_fell), np.concatenate(d_ret)
        n = len(df)

        def se(x, n=n):
            return float(x.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")

        lines.append(
            f"| {fb} | {n} | {_fmt(df.mean(), se(df), 1, 100.0)} | {_fmt(dr.mean(), se(dr), 1)} "
            f"| {int(np.sum(df > 0))} | {int(np.sum(df < 0))} |"
        )
    return "\n".join(lines) + "\n"


def plot_curves(results: list[dict[str, Any]], path: Path) -> None:
    """Selection-evaluation return and fall rate vs training steps, one colour per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for colour, fb in zip(("C0", "C1", "C2"), FEEDBACKS, strict=True):
        for k, r in enumerate(r for r in results if r["feedback"] == fb):
            data = np.load(Path(r["run_dir"]) / "evaluations.npz")
            t = data["timesteps"]
            style = dict(color=colour, ls=("-", "--", ":", "-.")[k % 4], marker="os^v"[k % 4])
            label = f"{fb} s{r['seed']}"
            axes[0].plot(t, data["results"].mean(axis=1), label=label, **style)
            if "falls" in data:
                axes[1].plot(t, 100 * data["falls"].mean(axis=1), label=label, **style)
    axes[0].set(xlabel="training steps", ylabel="selection return", title="deterministic return")
    axes[1].set(xlabel="training steps", ylabel="fall rate %", title="selection fall rate")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def best_runs(results: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each condition's run of the highest mean test return (the one its video shows)."""
    best = {}
    for fb in FEEDBACKS:
        runs = [r for r in results if r["feedback"] == fb]
        if runs:
            best[fb] = max(runs, key=lambda r: r["summary"]["return"])
    return best
