"""Feedback conditions compared walk by walk (`training.rl_compare`), on constructed outcomes
whose differences are counted here by hand."""

from __future__ import annotations

import numpy as np
import pytest

from training.rl_compare import compare_conditions, markdown_lines
from training.stats import mcnemar_exact

WALKS = list(range(2000000, 2000100))


def _falls(fell: set[int]) -> dict[int, bool]:
    return {w: (w - WALKS[0]) in fell for w in WALKS}


def test_one_seed_pairs_count_the_walks_that_differ():
    # none falls on walks 0-19; sensed saves 0-9 and spoils 50; estimated saves 0-7
    none = set(range(20))
    sensed = set(range(10, 20)) | {50}
    estimated = set(range(8, 20))
    got = compare_conditions(
        {
            ("none", 0): _falls(none),
            ("sensed", 0): _falls(sensed),
            ("estimated", 0): _falls(estimated),
        }
    )
    pairs = got["pairs"]
    assert set(pairs) == {"sensed-vs-none", "estimated-vs-none", "estimated-vs-sensed"}
    s = pairs["sensed-vs-none"]["per_seed"][0]
    assert (s["a_only"], s["b_only"], s["episodes"]) == (1, 10, 100)
    assert s["diff_points"] == pytest.approx(-9.0) and s["p"] == pytest.approx(mcnemar_exact(1, 10))
    e = pairs["estimated-vs-sensed"]["per_seed"][0]
    # estimated fell on 8, 9 where sensed did not; sensed fell on 50 alone
    assert (e["a_only"], e["b_only"]) == (2, 1)
    assert pairs["sensed-vs-none"]["seed_ci95"] is None  # one seed: no interval over seeds
    share = got["share"]
    assert share["gain_sensed_points"] == pytest.approx(9.0)
    assert share["gain_estimated_points"] == pytest.approx(8.0)
    assert share["walks"]["ratio"] == pytest.approx(8 / 9)
    assert share["walks"]["bounded"] and share["walks"]["lo"] < 8 / 9 < share["walks"]["hi"]
    assert share["sensed_gains"] and share["seeds_level"] is None
    text = "\n".join(markdown_lines(got))
    assert "| sensed-vs-none | 0 | 100 | -9.0" in text and "gain 0.89, 95% Fieller" in text


def test_seeds_pair_only_within_a_seed_and_average_over_seeds():
    rng = np.random.default_rng(0)
    falls, diffs = {}, []
    for seed in range(3):
        none = set(rng.choice(100, 20, replace=False).tolist())
        sensed = set(sorted(none)[: 10 + seed])  # saves 10 - seed of none's 20 falls
        falls[("none", seed)], falls[("sensed", seed)] = _falls(none), _falls(sensed)
        diffs.append(-(10 - seed))
    falls[("estimated", 5)] = _falls(set())  # a seed no other condition has: not paired
    got = compare_conditions(falls)
    assert set(got["pairs"]) == {"sensed-vs-none"} and "share" not in got
    pair = got["pairs"]["sensed-vs-none"]
    assert pair["seeds"] == [0, 1, 2]
    assert pair["mean_diff_points"] == pytest.approx(np.mean(diffs))
    lo, hi = pair["seed_ci95"]
    half = 4.302653 * np.std(diffs, ddof=1) / np.sqrt(3)  # t(0.975, 2)
    assert (lo, hi) == pytest.approx((np.mean(diffs) - half, np.mean(diffs) + half), rel=1e-5)
    # the walk is the unit: each walk's difference averaged over the 3 seeds (all seeds
    # meet the same 100 walks, so they are not 300 independent walks)
    by_walk = np.mean(
        [[falls[("sensed", s)][w] - falls[("none", s)][w] for w in WALKS] for s in range(3)], axis=0
    )
    w = pair["over_walks"]
    assert (w["walks"], w["seeds"]) == (100, 3)
    assert w["diff_points"] == pytest.approx(100 * by_walk.mean())
    half = 100 * 1.959964 * by_walk.std(ddof=1) / 10
    assert w["ci95"] == pytest.approx([w["diff_points"] - half, w["diff_points"] + half], rel=1e-5)
    assert compare_conditions({("none", 0): _falls(set())}) == {"pairs": {}}
    assert markdown_lines({"pairs": {}}) == []


def test_the_share_over_seeds_and_a_sensed_arm_that_does_not_gain():
    falls = {}
    for seed, (saved_s, saved_e) in enumerate([(10, 9), (12, 10), (9, 9)]):
        none = set(range(20))
        falls[("none", seed)] = _falls(none)
        falls[("sensed", seed)] = _falls(set(range(saved_s, 20)))
        falls[("estimated", seed)] = _falls(set(range(saved_e, 20)))
    share = compare_conditions(falls)["share"]
    assert share["seeds"] == [0, 1, 2] and share["sensed_gains"]
    level = share["seeds_level"]
    assert level["bounded"] and level["ratio"] == pytest.approx(28 / 31)
    assert level["lo"] < 28 / 31 < level["hi"]
    # a sensed arm that falls more than none: no share of a gain to report
    worse = {("none", 0): _falls({1, 2}), ("sensed", 0): _falls(set(range(30))),
             ("estimated", 0): _falls(set(range(10)))}  # fmt: skip
    share = compare_conditions(worse)["share"]
    assert not share["sensed_gains"] and share["gain_sensed_points"] == pytest.approx(-28.0)
    assert "does not gain significantly" in "\n".join(markdown_lines(compare_conditions(worse)))


def test_runs_of_a_seed_that_played_other_walks_are_refused():
    short = {w: f for w, f in _falls({1}).items() if w < WALKS[50]}
    with pytest.raises(ValueError, match="seed 0: none played 100 test walks and sensed 50"):
        compare_conditions({("none", 0): _falls({1}), ("sensed", 0): short})


def test_a_designs_comparison_is_merged_rendered_and_replaced(tmp_path):
    import json
    from pathlib import Path

    from training.rl_markdown import rl_section
    from training.rl_report import merge_into

    root = Path(__file__).resolve().parents[2]
    path = tmp_path / "summary.json"
    path.write_text((root / "docs/results/feedback/summary.json").read_text())
    falls = {("none", 0): _falls({1, 2, 3}), ("sensed", 0): _falls({1})}
    gate = {"criterion": "c", "seeds_passing": 0, "seeds": 0, "passed": False}
    summary = {"arms": {}, "design": "d", "gate": gate, "command": "c", "commit": "x",
               "conditions": compare_conditions(falls)}  # fmt: skip
    doc = merge_into(summary, path)
    assert doc["rl_conditions"]["d"]["pairs"]["sensed-vs-none"]["mean_diff_points"] == -2.0
    assert "### Feedback conditions of design `d`" in "\n".join(rl_section(doc))
    summary["conditions"] = compare_conditions({("none", 0): _falls({1})})
    assert "d" not in merge_into(summary, path).get("rl_conditions", {})
    assert "d" not in json.loads(path.read_text()).get("rl_conditions", {})
