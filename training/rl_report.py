"""The report of the residual-policy grid (`training.tools.rl_grid`): the RL arms.

Every figure comes from the grid's files (run folders, episode chunk files), so
the report can be rebuilt at any time (``python -m training.tools.rl_report``).

Statistics as in part 1 (`training.stats`): per seed a Wilson interval and the
paired difference against controller (b) on the same test episodes with an exact
McNemar p-value; across seeds the mean, the seed spread (sample standard
deviation of the per-seed fall rates) and what that spread lets the run resolve.
Controller (b)'s test outcomes are the committed part-1 run's
(``docs/results/feedback/test_episodes.json``) when the task is part 1's, checked
against (b) re-run on the first test chunk; otherwise (b)'s re-run chunk.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from training.stats import Z80, Z95, gate_pass_probability, paired, wilson

PART1_EPISODES = Path(__file__).resolve().parents[1] / "docs/results/feedback/test_episodes.json"
GATE_POINTS = 5.0
GATE_EPISODES = 200
REWARD_ONLY = ("com_tolerance_m", "com_weight", "upright_weight", "action_weight", "fall_penalty")
"""Task config keys that only weigh the reward (`training.actions.FootstepAnkleTask`)."""
B_IDLE = ("trunk_tilt_scale_rad",)
"""Task config keys of action components (b) leaves at 0 (`training.hip.TrunkTiltTask`: with
the trunk upright (b) walks bit for bit as in the task, tested), so (b)'s episodes are
part 1's whatever their value; the report's re-run of (b) in the runs' env checks it."""


def _rows(out: Path, arm: str, split: str) -> list[dict]:
    files = sorted(
        (out / "episodes" / arm).glob(f"{split}-*.json"), key=lambda p: int(p.stem.split("-")[1])
    )
    return [r for f in files for r in json.loads(f.read_text())["rows"]]


def _b_falls(out: Path, runs: list[str], n: int) -> tuple[dict[int, bool], dict]:
    """Controller (b)'s fall per test seed, and where it came from (with the check)."""
    from training.config import load_saved_config
    from training.experiment import PRESETS, task_config

    cfg, extra = load_saved_config(out / "runs" / runs[0] / "config.yml")
    rerun = {r["seed"]: bool(r["fell"]) for r in _rows(out, "imu-ankle", "test")}
    part1 = task_config(PRESETS["full"], extra["base_params"]["attitude_kp"])
    # the reward's weights change what is learnt, not the episodes (b) meets; nor do the
    # action components (b) leaves at 0
    keep = (*REWARD_ONLY, *B_IDLE)
    same_episodes = dataclasses.replace(cfg.task, **{k: getattr(part1, k) for k in keep}) == part1
    if same_episodes and PART1_EPISODES.exists():
        doc = json.loads(PART1_EPISODES.read_text())
        committed = dict(
            zip(doc["seeds"], map(bool, doc["arms"]["imu-ankle"]["fell"]), strict=True)
        )
        agree = sum(committed[s] == f for s, f in rerun.items())
        source = {
            "source": "docs/results/feedback/test_episodes.json (part 1)",
            "rerun_check": f"{agree}/{len(rerun)} re-run episodes fall as committed",
        }
        return committed, source
    return rerun, {"source": f"controller (b) re-run on {len(rerun)} episodes", "n": n}


def _seed_interval(rates: np.ndarray) -> list[float]:
    from scipy import stats as st

    k = rates.size
    if k < 2:
        return [float("nan"), float("nan")]
    half = st.t.ppf(0.975, k - 1) * rates.std(ddof=1) / math.sqrt(k)
    return [max(0.0, float(rates.mean() - half)), min(1.0, float(rates.mean() + half))]


def arm_name(feedback: str, design: str = "pilot") -> str:
    """The summary key of a design's RL arm: ``rl-<feedback>`` for the pilot design,
    ``rl-<feedback>-<design>`` for another (`training.rl_train.PRESETS`)."""
    return f"rl-{feedback}" if design == "pilot" else f"rl-{feedback}-{design}"


DESIGN_KEYS = {
    "ppo": ("learning_rate", "target_kl", "actor_warmup_steps", "log_std_init"),
    "sac": (
        "learning_rate",
        "batch_size",
        "train_freq",
        "ent_coef",
        "target_entropy",
        "actor_warmup_steps",
        "actor_learning_rate",
        "residual_anchor",
        "fixed_exploration",
        "log_std_init",
    ),
}
"""Each learner's hyperparameters that tell the designs apart, recorded with each arm
(beside ``algo`` and `TASK_KEYS`)."""
TASK_KEYS = (
    "com_weight",
    "upright_weight",
    "action_weight",
    "fall_penalty",
    "trunk_tilt_scale_rad",
)


def design_config(cfg) -> dict:
    """The values that tell a run's design apart (`DESIGN_KEYS`, `TASK_KEYS`)."""
    out: dict = {"algo": cfg.algo}
    out.update({f"hyperparams.{k}": getattr(cfg.hyperparams, k) for k in DESIGN_KEYS[cfg.algo]})
    out.update({f"task.{k}": getattr(cfg.task, k) for k in TASK_KEYS})
    return out


def arm_summary(
    out: Path, runs: list[str], test_episodes: int, design: str = "pilot"
) -> dict[str, dict]:
    """One ``"kind": "rl"`` arm per feedback condition of ``runs`` (``<feedback>-s<seed>``)."""
    from training.config import load_saved_config

    b, b_source = _b_falls(out, runs, test_episodes)
    arms: dict[str, dict] = {}
    for name in runs:
        cfg, extra = load_saved_config(out / "runs" / name / "config.yml")
        rows = _rows(out, name, "test")[:test_episodes]
        fell = [bool(r["fell"]) for r in rows]
        seeds = [r["seed"] for r in rows]
        if any(s not in b for s in seeds):
            raise ValueError(f"{name}: test seeds without a controller (b) outcome")
        lo, hi = wilson(int(sum(fell)), len(fell))
        done = json.loads((out / "runs" / name / "done.json").read_text())
        arm = arms.setdefault(
            arm_name(extra["feedback"], design),
            {
                "kind": "rl",
                "design": design,
                "design_config": design_config(cfg),
                "feedback": extra["feedback"],
                "base": "imu-ankle",
                "base_params": extra["base_params"],
                "seeds": [],
                "per_seed": [],
                "steps": cfg.n_timesteps,
                "b_outcomes": b_source,
                "commit": extra.get("commit", "unknown"),
            },
        )
        arm["seeds"].append(int(extra["seed"]))
        arm["per_seed"].append(
            {
                "seed": int(extra["seed"]),
                "episodes": len(fell),
                "fall_rate": float(np.mean(fell)),
                "ci95": [lo, hi],
                "vs_imu_ankle": paired(fell, [b[s] for s in seeds]),
                "frames_per_s": done.get("frames_per_s"),
                "train_wall_s": done.get("train_wall_s"),
            }
        )
    for arm in arms.values():
        per = arm["per_seed"]
        rates = np.array([p["fall_rate"] for p in per])
        diffs = np.array([p["vs_imu_ankle"]["diff_points"] for p in per])
        k = len(per)
        spread = float(100 * rates.std(ddof=1)) if k > 1 else float("nan")
        arm.update(
            {
                "episodes": min(p["episodes"] for p in per),
                "fall_rate": float(rates.mean()),
                # 95% t interval of the mean over seeds (the seed, not the episode, is the unit)
                "ci95": _seed_interval(rates),
                "seed_spread_points": spread,
                "mean_diff_vs_imu_ankle_points": float(diffs.mean()),
                # two conditions of k seeds each, compared by their seed means
                "resolvable_between_conditions_points": (Z95 + Z80) * spread * math.sqrt(2 / k)
                if k > 1
                else float("nan"),
                # how hard the gate is for this design (test noise only)
                "gate_pass_probability": _gate_chance(per, k),
            }
        )
    return arms


def _gate_chance(per: list[dict], k: int) -> dict:
    """The chance that a fresh run of max(k, 3) seeds, each with exactly this arm's mean
    gain (no seed-to-seed spread), passes the gate on its 200 walks and on as many walks
    as this arm was tested on (`training.stats.gate_pass_probability`)."""
    counts = [
        (p["vs_imu_ankle"]["a_only"], p["vs_imu_ankle"]["b_only"], p["episodes"]) for p in per
    ]
    discordance = float(np.mean([(a + b) / n for a, b, n in counts]))
    gain = float(np.mean([100 * (b - a) / n for a, b, n in counts]))
    seeds, walks = max(k, 3), min(n for _, _, n in counts)
    out = {"seeds": seeds, "discordance": discordance, "gain_points": gain}
    for key, n in (("p", GATE_EPISODES), ("p_at_test_episodes", walks)):
        # a policy that is (b) on every test walk has no discordance and cannot gain
        out[key] = (
            gate_pass_probability(gain, discordance, n, seeds, gate_points=GATE_POINTS)
            if discordance > 0
            else 0.0
        )
    out["episodes"], out["test_episodes"] = GATE_EPISODES, walks
    return out


def gate(arms: dict[str, dict]) -> dict:
    """The pilot gate: every seed beats (b) by >= 5 points on >= 200 paired episodes."""
    seeds = [p for a in arms.values() for p in a["per_seed"]]
    ok = [
        p["vs_imu_ankle"]["diff_points"] <= -GATE_POINTS and p["episodes"] >= GATE_EPISODES
        for p in seeds
    ]
    return {
        "criterion": f"every seed beats imu-ankle by >= {GATE_POINTS:g} points on >= "
        f"{GATE_EPISODES} paired test episodes",
        "seeds_passing": int(sum(ok)),
        "seeds": len(ok),
        "passed": bool(ok) and all(ok),
    }


def plot_curves(
    out: Path, runs: list[str], path: Path, b_monitor: list[bool] | None = None
) -> None:
    """Fall rate against training steps, per seed: monitoring episodes (deterministic,
    markers; at step 0 the policy is controller (b) exactly, so the curve starts from
    (b)'s rate there) and training episodes (stochastic, dashed, per monitoring
    interval). ``b_monitor``: (b)'s falls on the monitoring episodes, if the grid has
    not run them (its ``imu-ankle`` monitor chunk) yet."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = _rows(out, "imu-ankle", "monitor")
    b = [bool(r["fell"]) for r in rows] if rows else b_monitor
    rate_b = None if not b else 100 * float(np.mean(b))
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for i, name in enumerate(runs):
        if not (out / "runs" / name / "curve.json").exists():
            continue
        curve = json.loads((out / "runs" / name / "curve.json").read_text())
        steps = [0] + [m["steps"] for m in curve["monitor"]]
        color = f"C{i}"
        mon = [100 * m["fall_rate"] for m in curve["monitor"]]
        if rate_b is not None:
            xs, ys = steps, [rate_b, *mon]
        else:
            xs, ys = steps[1:], mon
        ax.plot(xs, ys, "o-", color=color, label=f"{name} monitoring")
        ep = np.array(curve["episodes"], dtype=float).reshape(-1, 4)
        rate = [
            ep[(ep[:, 0] > a) & (ep[:, 0] <= b_), 3].mean() * 100
            if ((ep[:, 0] > a) & (ep[:, 0] <= b_)).any()
            else np.nan
            for a, b_ in zip(steps[:-1], steps[1:], strict=True)
        ]
        ax.plot(steps[1:], rate, "--", color=color, alpha=0.6, label=f"{name} training episodes")
    if rate_b is not None:
        ax.axhline(rate_b, color="k", lw=1, label=f"controller (b), {len(b)} monitoring episodes")
    ax.set_xlabel("training steps")
    ax.set_ylabel("fall rate, %")
    ax.set_title("Residual policies on controller (b): falls during training")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(summary: dict) -> str:
    """``results.md`` of the RL arms."""
    lines = [
        "# Residual policies on controller (b)",
        "",
        f"Commands: `{summary['command']}`; commit `{summary['commit']}`.",
        "",
        "| arm | seed | test episodes | fall rate % [95% Wilson] | vs imu-ankle, points "
        "[95% CI] | policy fell, (b) not | (b) fell, policy not | McNemar p | frames/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, a in summary["arms"].items():
        for p in a["per_seed"]:
            v, (lo, hi) = p["vs_imu_ankle"], p["ci95"]
            fps = p["frames_per_s"]
            lines.append(
                f"| {name} | {p['seed']} | {p['episodes']} | {100 * p['fall_rate']:.1f} "
                f"[{100 * lo:.1f}, {100 * hi:.1f}] | {v['diff_points']:+.1f} [{v['ci95'][0]:+.1f}, "
                f"{v['ci95'][1]:+.1f}] | {v['a_only']} | {v['b_only']} | {v['p']:.2g} | "
                f"{'-' if fps is None else f'{fps:.0f}'} |"
            )
    for name, a in summary["arms"].items():
        lines += [
            "",
            f"`{name}`: mean fall rate {100 * a['fall_rate']:.1f}% over "
            f"{len(a['seeds'])} seeds, seed spread {a['seed_spread_points']:.1f} points; "
            f"mean change against imu-ankle {a['mean_diff_vs_imu_ankle_points']:+.1f} points. "
            f"With this spread, {len(a['seeds'])} seeds per condition resolve differences of "
            f"~{a['resolvable_between_conditions_points']:.1f} points between two conditions' "
            "seed means (power 0.8, alpha 0.05). Controller (b)'s outcomes: "
            f"{a['b_outcomes']['source']}"
            + (f"; {a['b_outcomes']['rerun_check']}." if "rerun_check" in a["b_outcomes"] else "."),
        ]
        if "gate_pass_probability" in a:
            c = a["gate_pass_probability"]
            lines[-1] += (
                " A design whose every seed gained exactly this mean (no seed-to-seed spread) "
                f"would pass a {c['seeds']}-seed gate on {c['episodes']} walks with probability "
                f"{c['p']:.2g}"
                + (
                    f", on {c['test_episodes']} with {c['p_at_test_episodes']:.2g}"
                    if c["test_episodes"] != c["episodes"]
                    else ""
                )
                + f" (the test's own noise, {100 * c['discordance']:.1f}% of walks discordant)."
            )
    g = summary["gate"]
    lines += [
        "",
        f"Pilot gate ({g['criterion']}): {g['seeds_passing']}/{g['seeds']} seeds pass: "
        f"{'passed' if g['passed'] else 'not passed'}.",
        "",
        "![training curves](training_curves.png)",
        "",
    ]
    return "\n".join(lines)


def write_report(out: Path, runs: list[str], test_episodes: int, design: str = "pilot") -> dict:
    """Write ``summary.json``, ``results.md`` and ``training_curves.png`` into ``out``."""
    command = (out / "command.txt").read_text() if (out / "command.txt").exists() else ""
    commits = [ln.split()[1] for ln in command.splitlines() if ln.startswith("commit ")]
    arms = arm_summary(out, runs, test_episodes, design)
    summary = {
        "command": _commands(command),
        "commit": commits[-1] if commits else "unknown",
        "design": design,
        "arms": arms,
        "gate": gate(arms),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot_curves(out, runs, out / "training_curves.png")
    (out / "results.md").write_text(markdown(summary))
    return summary


def _commands(text: str) -> str:
    """The distinct commands of a grid's ``command.txt`` in order (a resume repeats its
    command: counted, not repeated)."""
    runs: dict[str, int] = {}
    for ln in text.splitlines():
        if ln and not ln.startswith("commit "):
            cmd = ln.split(": ", 1)[-1]
            runs[cmd] = runs.get(cmd, 0) + 1
    return " / ".join(c if n == 1 else f"{c} (started {n} times: resumed)" for c, n in runs.items())


def merge_into(summary: dict, path: Path) -> dict:
    """Add (replace) a design's RL arms, its gate and its command in a
    feedback-experiment ``summary.json``; returns the merged document."""
    doc = json.loads(path.read_text())
    doc["arms"].update(summary["arms"])
    design = summary.get("design", "pilot")
    doc.setdefault("rl_gates", {})[design] = summary["gate"]
    doc.setdefault("rl_runs", {})[design] = {
        "command": summary["command"],
        "commit": summary["commit"],
    }
    path.write_text(json.dumps(doc, indent=1))
    return doc


def rl_section(doc: dict) -> list[str]:
    """Markdown lines on a feedback summary's RL arms: per seed against (b), the seed
    spread and what it resolves, each design's gate and command (empty: no RL arm)."""
    arms = {n: a for n, a in doc["arms"].items() if a.get("kind") == "rl"}
    if not arms:
        return []
    lines = [
        "",
        "## Residual policies on imu-ankle (the RL arms)",
        "",
        "Each a residual policy on controller (b) (PPO or SAC: the design's `algo`), the final "
        "model of each seed, tested on the "
        "first test episodes of the arms above (the number in the table); paired against (b) "
        "on the same episodes, per seed (a minus b).",
        "",
        "| arm | seed | fall rate % [95% Wilson] | vs imu-ankle, points [95% CI] | "
        "policy fell, (b) not | (b) fell, policy not | McNemar p |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, a in arms.items():
        for p in a["per_seed"]:
            v, (lo, hi) = p["vs_imu_ankle"], p["ci95"]
            lines.append(
                f"| {name} | {p['seed']} | {100 * p['fall_rate']:.1f} [{100 * lo:.1f}, "
                f"{100 * hi:.1f}] | {v['diff_points']:+.1f} [{v['ci95'][0]:+.1f}, "
                f"{v['ci95'][1]:+.1f}] | {v['a_only']} | {v['b_only']} | {v['p']:.2g} |"
            )
    lines.append("")
    for name, a in arms.items():
        k = len(a["seeds"])
        cfg = ", ".join(f"{key} {val}" for key, val in a.get("design_config", {}).items())
        lines.append(
            f"- `{name}` (design `{a.get('design', 'pilot')}`: {cfg or 'the pilot config'}): "
            f"{k} seeds of {a['steps']} steps; mean fall rate {100 * a['fall_rate']:.1f}%, "
            f"seed spread {a['seed_spread_points']:.1f} points, mean change against "
            f"imu-ankle {a['mean_diff_vs_imu_ankle_points']:+.1f} points; {k} seeds per "
            f"condition resolve ~{a['resolvable_between_conditions_points']:.1f} points "
            "between two conditions' seed means (power 0.8, alpha 0.05)."
        )
    for design, g in doc.get("rl_gates", {}).items():
        run = doc.get("rl_runs", {}).get(design, {})
        lines.append(
            f"- Gate of design `{design}` ({g['criterion']}): {g['seeds_passing']}/{g['seeds']} "
            f"seeds pass, {'passed' if g['passed'] else 'not passed'}. Command: "
            f"`{run.get('command', '?')}`, commit `{run.get('commit', '?')}`."
        )
    videos: dict[str, list[dict]] = {}
    for m in doc.get("media", []):
        if m["arm"] in arms:
            videos.setdefault(m["file"], []).append(m)
    for file, recs in videos.items():
        fell = ", ".join(f"s{m['run_seed']} {'fell' if m['fell'] else 'walked on'}" for m in recs)
        lines.append(
            f"- Video [{file}]({file}): controller (b) and `{recs[0]['arm']}`'s seeds on test "
            f"walk {recs[0]['seed']}, the first (b) falls in ({fell})."
        )
    return lines
