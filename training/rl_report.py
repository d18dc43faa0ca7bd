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

from training.rl_compare import compare_conditions
from training.rl_markdown import markdown
from training.stats import Z80, Z95, gate_chance, paired, wilson

PART1_EPISODES = Path(__file__).resolve().parents[1] / "docs/results/feedback/test_episodes.json"
GATE_POINTS = 5.0
GATE_EPISODES = 200
GATE_SEEDS = 3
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
                "gate_pass_probability": gate_chance(
                    [
                        (p["vs_imu_ankle"]["a_only"], p["vs_imu_ankle"]["b_only"], p["episodes"])
                        for p in per
                    ],
                    max(k, 3),
                    gate_episodes=GATE_EPISODES,
                    gate_points=GATE_POINTS,
                ),
            }
        )
    return arms


def run_falls(out: Path, runs: list[str], test_episodes: int) -> dict[tuple[str, int], dict]:
    """``(feedback, seed) -> {test walk seed: fell}`` of each run's first test walks."""
    from training.config import load_saved_config

    falls = {}
    for name in runs:
        _, extra = load_saved_config(out / "runs" / name / "config.yml")
        rows = _rows(out, name, "test")[:test_episodes]
        key = (extra["feedback"], int(extra["seed"]))
        if key in falls:
            raise ValueError(f"{name}: a second run of {key[0]} seed {key[1]} in --runs")
        falls[key] = {r["seed"]: bool(r["fell"]) for r in rows}
    return falls


def gate(arms: dict[str, dict]) -> dict:
    """The pilot gate: every seed of the `none` condition (the gate's, when present; else
    every arm's) beats (b) by >= 5 points on >= 200 paired episodes. The conditions of
    one seed are not separate seeds."""
    pool = [a for a in arms.values() if a["feedback"] == "none"] or list(arms.values())
    seeds = [p for a in pool for p in a["per_seed"]]
    ok = [
        p["vs_imu_ankle"]["diff_points"] <= -GATE_POINTS and p["episodes"] >= GATE_EPISODES
        for p in seeds
    ]
    return {
        "criterion": f"every seed (>= {GATE_SEEDS}) beats imu-ankle by >= {GATE_POINTS:g} "
        f"points on >= {GATE_EPISODES} paired test episodes",
        "seeds_passing": int(sum(ok)),
        "seeds": len(ok),
        "passed": len(ok) >= GATE_SEEDS and all(ok),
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
        "conditions": compare_conditions(run_falls(out, runs, test_episodes)),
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
    if summary.get("conditions", {}).get("pairs"):
        doc.setdefault("rl_conditions", {})[design] = summary["conditions"]
    else:  # re-merged without pairs: no stale comparison of the design stays
        doc.get("rl_conditions", {}).pop(design, None)
    doc.setdefault("rl_runs", {})[design] = {
        "command": summary["command"],
        "commit": summary["commit"],
    }
    path.write_text(json.dumps(doc, indent=1))
    return doc
