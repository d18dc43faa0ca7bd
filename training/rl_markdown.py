"""Markdown of the RL arms (`training.rl_report`): a grid's ``results.md`` and the RL
section of the feedback experiment's results (`training.tools.feedback_report`).

Both read only the summary documents, never the grid's files, so a committed
``summary.json`` renders again without the runs.
"""

from __future__ import annotations

from training.rl_compare import markdown_lines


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
    ]
    lines += [*markdown_lines(summary.get("conditions", {})), ""]
    return "\n".join(lines)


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
    for design, comparison in doc.get("rl_conditions", {}).items():
        lines += markdown_lines(comparison, f"### Feedback conditions of design `{design}`")
    return lines
