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
    assert share["seeds_level"] is None
    text = "\n".join(markdown_lines(got))
    assert "| sensed-vs-none | 0 | 100 | -9.0" in text and "share 0.89" in text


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
    assert pair["pooled"]["episodes"] == 300 and pair["pooled"]["b_only"] == 27
    assert compare_conditions({("none", 0): _falls(set())}) == {"pairs": {}}
    assert markdown_lines({"pairs": {}}) == []
