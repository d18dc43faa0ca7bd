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
walk as the unit: each walk's difference averaged over the seeds, then a normal
interval over walks (the test's noise alone, given these policies; every seed meets
the same walks, so a walk's outcomes under several seeds are not independent and are
not counted as separate walks). Then the issue's target, the estimated arm's gain over
`none` as a share of the sensed arm's, with Fieller's interval
(`training.stats.fieller_ratio`) over walks and, from 3 seeds, over seed means; a
share is a share only of a gain, so it is reported only when the sensed arm gains
significantly over `none` (else the line says it does not).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as _st

from training.stats import Z95, fieller_ratio, paired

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
    """The conditions' outcomes on their walks, which must be the same walks."""
    walks = {a: sorted(falls[(a, seed)]) for a in arms}
    first = walks[arms[0]]
    for a in arms[1:]:
        if walks[a] != first:
            raise ValueError(
                f"seed {seed}: {a} played {len(walks[a])} test walks and {arms[0]} "
                f"{len(first)}, not the same walks; test both on the same --test-episodes"
            )
    if not first:
        raise ValueError(f"seed {seed}: no test walks for {', '.join(arms)}")
    return {a: np.array([falls[(a, seed)][w] for w in first], dtype=float) for a in arms}


def _walk_mean(per_seed: list[np.ndarray]) -> np.ndarray:
    """Each walk's value averaged over the seeds (the walk is the unit)."""
    return np.mean(np.stack(per_seed), axis=0)


def _over_walks(d: np.ndarray, seeds: int) -> dict:
    """Mean, normal 95% interval and count of per-walk differences (shares, not %)."""
    se = float(d.std(ddof=1) / math.sqrt(d.size)) if d.size > 1 else float("nan")
    m = float(d.mean())
    return {
        "walks": int(d.size),
        "seeds": seeds,
        "diff_points": 100 * m,
        "ci95": [100 * (m - Z95 * se), 100 * (m + Z95 * se)],
    }


def compare_conditions(falls: dict[tuple[str, int], dict[int, bool]]) -> dict:
    """Every pair of `PAIRS` trained on a common seed, and the estimated/sensed gain share.

    Args:
        falls: ``(feedback, seed) -> {test walk seed: fell}``, one entry per finished run;
            the runs of one seed must have played the same walks.

    Returns:
        ``pairs``: ``"a-vs-b"`` -> ``per_seed`` (`training.stats.paired` of a against b,
        with its ``seed``), ``seeds``, ``mean_diff_points`` and its ``seed_ci95`` (t over
        seeds, None below 2 seeds), ``over_walks`` (each walk's difference averaged over
        the seeds, the walk as the unit). ``share`` (when some seed has all three
        conditions): the gains over none of both force arms (points, positive = fewer
        falls), ``sensed_gains`` (the sensed gain is positive and told from 0 over walks:
        only then is a share a share), the estimated gain's share of the sensed one with
        Fieller's interval over walks (``walks``) and over seed means (``seeds_level``,
        None below 3 seeds), the ``target`` share and the seeds used. A pair with no
        common seed is left out.

    Raises:
        ValueError: runs of one seed that played different walks.
    """
    out: dict = {"pairs": {}}
    for a, b in PAIRS:
        seeds = sorted(s for f, s in falls if f == a and (b, s) in falls)
        if not seeds:
            continue
        per, diffs_by_walk = [], []
        for s in seeds:
            got = _common(falls, (a, b), s)
            per.append({"seed": s, **paired(got[a], got[b])})
            diffs_by_walk.append(got[a] - got[b])
        if len({d.size for d in diffs_by_walk}) > 1:
            raise ValueError(f"{a} vs {b}: the seeds played different numbers of test walks")
        diffs = [p["diff_points"] for p in per]
        out["pairs"][f"{a}-vs-{b}"] = {
            "a": a,
            "b": b,
            "seeds": seeds,
            "per_seed": per,
            "mean_diff_points": float(np.mean(diffs)),
            "seed_ci95": _t_interval(diffs),
            "over_walks": _over_walks(_walk_mean(diffs_by_walk), len(seeds)),
        }
    three = ("none", "sensed", "estimated")
    seeds = sorted(s for f, s in falls if f == "none" and all((c, s) in falls for c in three))
    if seeds:
        gains_e, gains_s = [], []
        for s in seeds:
            got = _common(falls, three, s)
            gains_e.append(got["none"] - got["estimated"])  # +1: estimated saved a none fall
            gains_s.append(got["none"] - got["sensed"])
        ge, gs = _walk_mean(gains_e), _walk_mean(gains_s)
        walks = fieller_ratio(ge, gs)
        out["share"] = {
            "target": TARGET_SHARE,
            "seeds": seeds,
            "gain_estimated_points": 100 * float(ge.mean()),
            "gain_sensed_points": 100 * float(gs.mean()),
            "sensed_gains": bool(gs.mean() > 0 and walks["bounded"]),
            "walks": walks,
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
        ci, w = pair["seed_ci95"], pair["over_walks"]
        lines.append(
            f"- `{key}`: mean over {len(pair['seeds'])} seed(s) {pair['mean_diff_points']:+.1f} "
            "points"
            + (
                f" [{ci[0]:+.1f}, {ci[1]:+.1f}] (t over seeds)"
                if ci
                else " (one seed: no interval over seeds)"
            )
            + f"; with the walk as the unit ({w['walks']} walks, each averaged over its "
            f"{w['seeds']} seed(s)) [{w['ci95'][0]:+.1f}, {w['ci95'][1]:+.1f}]."
        )
    share = comparison.get("share")
    if share:
        w = share["walks"]
        gains = (
            f"Estimated and sensed gains over none (seeds {share['seeds']}): "
            f"{share['gain_estimated_points']:+.1f} and {share['gain_sensed_points']:+.1f} "
            "points of fall rate saved"
        )
        if share["sensed_gains"]:
            lines.append(
                f"- {gains}; the estimated arm's share of the sensed arm's gain "
                f"{w['ratio']:.2f}, 95% Fieller interval over walks {_interval(w)}, over "
                f"seeds {_interval(share['seeds_level'])}; target >= {share['target']:.2f}."
            )
        else:
            lines.append(
                f"- {gains}; the sensed arm does not gain significantly over none, so the "
                f"estimated arm's share of its gain (target >= {share['target']:.2f}) is "
                "not defined by this run."
            )
    return lines
