"""The report of `training.tools.feedback_experiment`: summary.json, results.md, a plot, GIFs.

Everything is computed from the episode files the experiment wrote, so the
report can be rebuilt at any time (``python -m training.tools.feedback_report OUT``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from training.experiment import ARM, ARMS, PRESETS, make_arm_env, run_episode
from training.stats import paired, wilson
from training.tools._cli import fail, parser

PAIRS = (
    ("imu-ankle", "walker"),
    ("cop-sensed", "walker"),
    ("cop-estimated-effort-aware", "walker"),
    ("cop-estimated-paper", "walker"),
    ("cop-sensed", "imu-ankle"),
    ("cop-estimated-effort-aware", "imu-ankle"),
    ("cop-estimated-paper", "imu-ankle"),
    ("cop-estimated-effort-aware", "cop-sensed"),
    ("cop-estimated-paper", "cop-sensed"),
    ("cop-estimated-paper", "cop-estimated-effort-aware"),
)
"""(a, b) pairs compared episode by episode; the difference is a minus b."""


def _test_rows(out: Path, preset_name: str, chosen: dict) -> dict[str, list[dict]]:
    from training.tools.feedback_experiment import load_rows

    preset = PRESETS[preset_name]
    return {a.name: load_rows(out, a.name, chosen[a.name], "test", preset) for a in ARMS}


def gain_ratio(
    fell_b: np.ndarray, fell_est: np.ndarray, fell_sensed: np.ndarray, n_boot: int = 4000
) -> dict[str, float]:
    """Share of the sensed arm's gain over (b) that the estimated arm reaches.

    ``ratio = (rate_b - rate_est) / (rate_b - rate_sensed)`` with a 95% paired
    bootstrap interval over episodes (resamples where the sensed gain is 0 dropped).
    """
    gain_s = fell_b.mean() - fell_sensed.mean()
    gain_e = fell_b.mean() - fell_est.mean()
    rng = np.random.default_rng(0)
    n = fell_b.size
    ratios = []
    for _ in range(n_boot):
        i = rng.integers(0, n, n)
        gs = fell_b[i].mean() - fell_sensed[i].mean()
        if gs != 0:
            ratios.append((fell_b[i].mean() - fell_est[i].mean()) / gs)
    lo, hi = np.percentile(ratios, [2.5, 97.5]) if ratios else (np.nan, np.nan)
    return {
        "sensed_gain_points": 100 * float(gain_s),
        "estimated_gain_points": 100 * float(gain_e),
        "ratio": float(gain_e / gain_s) if gain_s != 0 else float("nan"),
        "ci95": [float(lo), float(hi)],
    }


def summarize(out: Path, preset_name: str, chosen: dict, selection: dict, commit: str) -> dict:
    """The ``summary.json`` document."""
    rows = _test_rows(out, preset_name, chosen)
    arms = {}
    for name, rs in rows.items():
        fell = np.array([r["fell"] for r in rs])
        lo, hi = wilson(int(fell.sum()), fell.size)
        rmse = [r["est_corner_rmse_pct_mg"] for r in rs if r["est_corner_rmse_pct_mg"] is not None]
        arms[name] = {
            "kind": "controller",
            "feedback": ARM[name].label,
            "episodes": int(fell.size),
            "seeds": 1,
            "fall_rate": float(fell.mean()),
            "ci95": [lo, hi],
            "params": chosen[name],
            "selection": selection.get(name, []),
            "selection_episodes": PRESETS[preset_name].select_episodes,
            "est_corner_rmse_pct_mg": float(np.mean(rmse)) if rmse else None,
        }
    pairs = []
    for a, b in PAIRS:
        res = paired([r["fell"] for r in rows[a]], [r["fell"] for r in rows[b]])
        pairs.append({"a": a, "b": b, **res})
    fell = {k: np.array([r["fell"] for r in v], dtype=float) for k, v in rows.items()}
    return {
        "commit": commit,
        "preset": preset_name,
        "arms": arms,
        "paired": pairs,
        "gain_over_imu_ankle": {
            est: gain_ratio(fell["imu-ankle"], fell[est], fell["cop-sensed"])
            for est in ("cop-estimated-effort-aware", "cop-estimated-paper")
        },
    }


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def markdown(summary: dict, command: str) -> str:
    """``results.md``: the arms, the paired differences, what the run could resolve."""
    rl = any(a["kind"] == "rl" for a in summary["arms"].values())
    lines = [
        "# The feedback experiment: deterministic controllers"
        + (" and residual policies" if rl else ""),
        "",
        f"Command: `{command.strip()}`; commit `{summary['commit']}`.",
        "",
        "| arm | feedback | fall rate % [95% Wilson] | test episodes | chosen gains |"
        " estimator corner RMSE % mg |",
        "|---|---|---|---|---|---|",
    ]
    for name, a in summary["arms"].items():
        lo, hi = a["ci95"]
        if a["kind"] == "rl":  # the mean of its seeds, a t interval over seeds
            algo = a.get("design_config", {}).get("algo", "ppo").upper()
            gains = f"{algo} residual on {a['base']}, design `{a['design']}`"
            n = f"{a['episodes']} x {len(a['seeds'])} seeds"
        else:
            gains = ", ".join(f"{k} {v:g}" for k, v in a["params"].items()) or "-"
            n = str(a["episodes"])
        rmse = a.get("est_corner_rmse_pct_mg")
        rmse = "-" if rmse is None else f"{rmse:.2f}"
        lines.append(
            f"| {name} | {a['feedback']} | {_pct(a['fall_rate'])} [{_pct(lo)}, {_pct(hi)}] | "
            f"{n} | {gains} | {rmse} |"
        )
    lines += [
        "",
        "Paired on the same episodes (a minus b; a negative difference: a falls less):",
        "",
        "| a | b | difference, points [95% CI] | a fell, b not | b fell, a not |"
        " exact McNemar p | resolvable, points |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in summary["paired"]:
        lo, hi = p["ci95"]
        lines.append(
            f"| {p['a']} | {p['b']} | {p['diff_points']:+.1f} [{lo:+.1f}, {hi:+.1f}] | "
            f"{p['a_only']} | {p['b_only']} | {p['p']:.2g} | {p['resolvable_points']:.1f} |"
        )
    lines += [
        "",
        "'Resolvable' is the smallest true difference that this many paired episodes, with "
        "the observed share of discordant pairs, detect with power 0.8 at alpha 0.05.",
        "",
        "Share of the sensed arm's gain over `imu-ankle` reached without force sensors "
        "(95% paired bootstrap):",
        "",
        "| arm | its gain over imu-ankle, points | sensed gain, points | share [95% CI] |",
        "|---|---|---|---|",
    ]
    for name, g in summary["gain_over_imu_ankle"].items():
        lo, hi = g["ci95"]
        lines.append(
            f"| {name} | {g['estimated_gain_points']:+.1f} | {g['sensed_gain_points']:+.1f} | "
            f"{g['ratio']:.2f} [{lo:.2f}, {hi:.2f}] |"
        )
    lines += ["", "Selection (fall rate on the selection episodes per grid point):", ""]
    for name, a in summary["arms"].items():
        if a.get("selection"):
            pts = "; ".join(
                ", ".join(f"{k} {v:g}" for k, v in s["params"].items())
                + f": {_pct(s['fall_rate'])}%"
                for s in a["selection"]
            )
            lines.append(f"- `{name}` ({a['selection_episodes']} episodes): {pts}")
    from training.rl_markdown import rl_section

    return "\n".join(lines + rl_section(summary)) + "\n"


def render(summary: dict, folder: Path) -> None:
    """Rewrite ``results.md`` and ``fall_rates.png`` in ``folder`` from a summary (the
    experiment's command from the summary's ``command``, else ``command.txt``)."""
    command = summary.get("command")
    if command is None:
        text = (folder / "command.txt").read_text() if (folder / "command.txt").exists() else ""
        command = text.splitlines()[0] if text else "(unknown)"
    (folder / "results.md").write_text(markdown(summary, command))
    plot(summary, folder / "fall_rates.png")


def plot(summary: dict, path: Path) -> None:
    """Fall rate per arm with its 95% Wilson interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["arms"])
    rate = np.array([summary["arms"][n]["fall_rate"] for n in names]) * 100
    ci = np.array([summary["arms"][n]["ci95"] for n in names]) * 100
    fig, ax = plt.subplots(figsize=(7.6, 3.4 + 0.25 * max(0, len(names) - 5)))
    y = np.arange(len(names))[::-1]
    err = np.clip([rate - ci[:, 0], ci[:, 1] - rate], 0.0, None)
    ax.errorbar(rate, y, xerr=err, fmt="o", capsize=4)
    labels = [f"{n} ({len(summary['arms'][n]['seeds'])} seeds)"
              if summary["arms"][n]["kind"] == "rl" else n for n in names]  # fmt: skip
    ax.set_yticks(y, labels)
    rl = [summary["arms"][n] for n in names if summary["arms"][n]["kind"] == "rl"]
    tail = "; RL: seed mean, t over seeds)" if rl else ")"
    ax.set_xlabel("fall rate, % of test episodes (95% interval: Wilson" + tail)
    n = summary["arms"][names[0]]["episodes"]
    title = f"One push of 250-500 N per walk, {n} paired test episodes"
    if rl:
        title += f" (RL: {min(a['episodes'] for a in rl)} per seed)"
    ax.set_title(title, fontsize=10 if rl else None)
    ax.set_xlim(0, max(100, ci.max() + 5) if rate.max() > 60 else ci.max() + 10)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_media(out: Path, preset_name: str, chosen: dict, rows: dict[str, list[dict]]) -> list:
    """One GIF of the same pushed test episode (the first one the walker falls in), every
    arm side by side (``media/all_arms.gif``, 12.5 frames/s, real time); one record per
    arm (seed, fell)."""
    from tqdm.auto import tqdm

    from training.video import write_side_by_side

    walker = rows["walker"]
    pick = next((r for r in walker if r["fell"]), walker[0])
    start = pick["push_start_s"]
    window = (max(0.0, start - 0.5), start + PRESETS[preset_name].gif_seconds)
    media = out / "media"
    media.mkdir(parents=True, exist_ok=True)
    written, tiles = [], []
    for arm in tqdm(ARMS, desc="media", unit="arm", leave=False):
        env, ctrl = make_arm_env(
            arm, PRESETS[preset_name], chosen[arm.name], render_mode="rgb_array", width=160,
            height=120,
        )  # fmt: skip
        frames: list = []
        rec = run_episode(env, ctrl, pick["seed"], frames, window)
        env.close()
        tiles.append((arm.name + (" (fell)" if rec["fell"] else ""), frames))
        written.append({"arm": arm.name, "seed": pick["seed"], "fell": rec["fell"],
                        "file": "media/all_arms.gif"})  # fmt: skip
    # one frame per 8 control steps: 80 ms
    write_side_by_side(tiles, media / "all_arms.gif", frame_ms=80.0)
    return written


def write_report(out: Path, preset_name: str, chosen: dict, selection: dict,
                 media: bool = True) -> dict:  # fmt: skip
    """Write ``summary.json``, ``results.md``, ``fall_rates.png`` (and GIFs) into ``out``."""
    command_file = out / "command.txt"
    command = command_file.read_text() if command_file.exists() else "(unknown)\ncommit unknown"
    commit = command.split("commit ")[-1].strip()
    summary = summarize(out, preset_name, chosen, selection, commit)
    if media:
        summary["media"] = write_media(out, preset_name, chosen, _test_rows(out, preset_name,
                                                                            chosen))  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "results.md").write_text(markdown(summary, command.splitlines()[0]))
    plot(summary, out / "fall_rates.png")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser(
        "training.tools.feedback_report",
        "Rebuild the report of a finished training.tools.feedback_experiment run.",
    )
    ap.add_argument("out", type=Path, help="the experiment's --out folder")
    ap.add_argument("--preset", choices=sorted(PRESETS), default="full", help="the run's preset")
    ap.add_argument("--no-media", action="store_true", help="skip the GIFs")
    args = ap.parse_args(argv)
    path = args.out / "chosen.json"
    if not path.exists():
        fail(ap, f"{path} not found: has the experiment finished its selection?")
    doc = json.loads(path.read_text())
    write_report(args.out, args.preset, doc["chosen"], doc["selection"], not args.no_media)
    print(f"report written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
