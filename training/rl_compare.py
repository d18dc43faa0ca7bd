"""Feedback conditions compared walk by walk: the question of the RL arms.

For one training seed the three conditions start from the identical policy and
meet the identical training episodes (`training.asymmetric`: the force inputs'
weights start at zero, the random streams are the seed's); they differ only in
what the actor reads. Tested on the same walks, two conditions of one seed are
therefore paired walk by walk, which is much sharper than comparing seed means:
only the walks where one fell and the other did not carry the difference.

Per pair of conditions (a minus b, percentage points of fall rate): each seed's
paired difference with its exact McNemar p, the mean over seeds with a t interval
over seeds (the seed as the unit: it holds the training's own variation), and the
walks of all seeds pooled (the test's noise alone, given these policies). Then the
issue's target, the estimated arm's gain over `none` as a share of the sensed
arm's, with Fieller's interval (`training.stats.fieller_ratio`), walk by walk and,
from 3 seeds, over seeds.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as _st

from training.stats import fieller_ratio, paired

PAIRS = (("sensed", "none"), ("estimated", "none"), ("estimated", "sensed"))
"""The condition pairs compared (a, b): each force condition against none, then the two."""
TARGET_SHARE = 0.9
"""Issue 11's target: the estimated arm reaches >= 90% of the sensed arm's gain over none."""


def _t_interval(values: list[float]) -> list[float] | None:
    k = len(values)
    if k < 2:
        return None
    v = np.asarray(values, dtype=float)
    half = float(_st.t.ppf(0.975, k - 1) * v.std(ddof=1) / math.sqrt(k))
    return [float(v.mean()) - half, float(v.mean()) + half]


def _common(falls: dict[tuple[str, int], dict[int, bool]], arms: tuple[str, ...], seed: int):
    walks = sorted(set.intersection(*(set(falls[(a, seed)]) for a in arms)))
    return {a: np.array([falls[(a, seed)][w] for w in walks], dtype=float) for a in arms}


def compare_conditions(falls: dict[tuple[str, int], dict[int, bool]]) -> dict:
    """Every pair of `PAIRS` trained on a common seed, and the estimated/sensed gain share.

    Args:
        falls: ``(feedback, seed) -> {test walk seed: fell}``, one entry per finished run.

    Returns:
        ``pairs``: ``"a-vs-b"`` -> ``per_seed`` (`training.stats.paired` of a against b on
        the walks both played, with its ``seed``), ``seeds``, ``mean_diff_points`` and its
        ``seed_ci95`` (t over seeds, None below 2 seeds), ``pooled`` (all seeds' walks as
        one paired sample). ``share`` (when some seed has all three conditions): the
        estimated arm's gain over none divided by the sensed arm's, ``walks`` (Fieller
        over the pooled walks, normal) and ``seeds_level`` (Fieller over seed means, t;
        None below 3 seeds), with the ``target`` share and the seeds used. Empty dict
        entries are left out: a pair with no common seed is not reported.
    """
    out: dict = {"pairs": {}}
    for a, b in PAIRS:
        seeds = sorted(s for f, s in falls if f == a and (b, s) in falls)
        if not seeds:
            continue
        per, xa, xb = [], [], []
        for s in seeds:
            got = _common(falls, (a, b), s)
            per.append({"seed": s, **paired(got[a], got[b])})
            xa.append(got[a])
            xb.append(got[b])
        diffs = [p["diff_points"] for p in per]
        out["pairs"][f"{a}-vs-{b}"] = {
            "a": a,
            "b": b,
            "seeds": seeds,
            "per_seed": per,
            "mean_diff_points": float(np.mean(diffs)),
            "seed_ci95": _t_interval(diffs),
            "pooled": paired(np.concatenate(xa), np.concatenate(xb)),
        }
    three = ("none", "sensed", "estimated")
    seeds = sorted(s for f, s in falls if f == "none" and all((c, s) in falls for c in three))
    if seeds:
        gains_e, gains_s = [], []
        for s in seeds:
            got = _common(falls, three, s)
            gains_e.append(got["none"] - got["estimated"])  # +1: estimated saved a none fall
            gains_s.append(got["none"] - got["sensed"])
        ge, gs = np.concatenate(gains_e), np.concatenate(gains_s)
        out["share"] = {
            "target": TARGET_SHARE,
            "seeds": seeds,
            "gain_estimated_points": 100 * float(ge.mean()),
            "gain_sensed_points": 100 * float(gs.mean()),
            "walks": fieller_ratio(ge, gs),
            "seeds_level": fieller_ratio(
                [g.mean() for g in gains_e], [g.mean() for g in gains_s], df=len(seeds) - 1
            )
            if len(seeds) >= 3
            else None,
        }
    return out


def _interval(r: dict | None) -> str:
    if r is None:
        return "not computed (fewer than 3 seeds)"
    if not r["bounded"]:
        return "unbounded (the sensed arm's gain is not distinguishable from 0)"
    return f"[{r['lo']:.2f}, {r['hi']:.2f}]"


def markdown_lines(
    comparison: dict, title: str = "## Feedback conditions, walk by walk"
) -> list[str]:
    """The comparison as markdown lines under ``title`` (a table of every pair's seeds,
    then a line per pair and the gain share); empty when no pair was compared."""
    if not comparison.get("pairs"):
        return []
    lines = [
        "",
        title,
        "",
        "Two conditions of one seed start from the same policy and train on the same "
        "episodes; tested on the same walks they are paired walk by walk (a minus b).",
        "",
        "| a vs b | seed | walks | a minus b, points [95% CI] | a fell, b not | b fell, a not "
        "| McNemar p | resolves |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, pair in comparison["pairs"].items():
        for p in pair["per_seed"]:
            lines.append(
                f"| {key} | {p['seed']} | {p['episodes']} | {p['diff_points']:+.1f} "
                f"[{p['ci95'][0]:+.1f}, {p['ci95'][1]:+.1f}] | {p['a_only']} | {p['b_only']} "
                f"| {p['p']:.2g} | {p['resolvable_points']:.1f} |"
            )
    lines.append("")
    for key, pair in comparison["pairs"].items():
        ci = pair["seed_ci95"]
        pooled = pair["pooled"]
        lines.append(
            f"- `{key}`: mean over {len(pair['seeds'])} seed(s) {pair['mean_diff_points']:+.1f} "
            "points"
            + (
                f" [{ci[0]:+.1f}, {ci[1]:+.1f}] (t over seeds)"
                if ci
                else " (one seed: no interval)"
            )
            + f"; all walks pooled {pooled['diff_points']:+.1f} [{pooled['ci95'][0]:+.1f}, "
            f"{pooled['ci95'][1]:+.1f}], McNemar p {pooled['p']:.2g} ({pooled['a_only']} / "
            f"{pooled['b_only']}), resolving ~{pooled['resolvable_points']:.1f} points."
        )
    share = comparison.get("share")
    if share:
        w = share["walks"]
        ratio = "undefined" if w["ratio"] is None else f"{w['ratio']:.2f}"
        lines.append(
            f"- Estimated vs sensed gain over none (seeds {share['seeds']}): "
            f"{share['gain_estimated_points']:+.1f} against {share['gain_sensed_points']:+.1f} "
            f"points saved, share {ratio}, 95% Fieller interval over walks {_interval(w)}, "
            f"over seeds {_interval(share['seeds_level'])}; target >= {share['target']:.2f}."
        )
    return lines
