"""Statistics of fall rates: Wilson intervals, paired differences, exact McNemar tests.

Every arm of an experiment runs the same seeded episodes, so two arms are
compared episode by episode: only the discordant pairs (one fell, the other did
not) carry information about their difference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats as _st

Z95 = 1.959963984540054
"""Two-sided 95% normal quantile."""
Z80 = 0.8416212335729143
"""One-sided 80% normal quantile (power 0.8)."""


def wilson(falls: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (lo, hi) of a proportion ``falls / n`` (shares, not %)."""
    if n <= 0:
        raise ValueError(f"n must be > 0, got {n}")
    if not 0 <= falls <= n:
        raise ValueError(f"falls must be in [0, n], got {falls} of {n}")
    p = falls / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # exact at the ends (rounding would put the bound a hair past the rate)
    lo = 0.0 if falls == 0 else max(0.0, centre - half)
    hi = 1.0 if falls == n else min(1.0, centre + half)
    return lo, hi


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value for ``b`` and ``c`` discordant pairs."""
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts must be >= 0, got {b}, {c}")
    if b + c == 0:
        return 1.0
    return float(min(1.0, _st.binomtest(min(b, c), b + c, 0.5).pvalue))


def paired(a: Sequence[bool], b: Sequence[bool]) -> dict[str, float]:
    """Paired comparison of fall outcomes of arms ``a`` and ``b`` on the same episodes.

    Returns ``diff_points`` (fall rate of a minus b, percentage points), its 95%
    interval ``ci95`` (normal approximation on the per-episode differences),
    ``p`` (exact McNemar), the discordant counts ``a_only`` / ``b_only`` and
    ``resolvable_points``: the smallest true difference this many episodes with
    this discordance would detect with power 0.8 at alpha 0.05.
    """
    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size == 0:
        raise ValueError(f"need two equal non-empty 1-d outcome lists, got {x.shape}, {y.shape}")
    n = x.size
    d = x - y
    a_only, b_only = int((d > 0).sum()), int((d < 0).sum())
    mean = float(d.mean())
    sd = float(d.std(ddof=1)) if n > 1 else 0.0
    se = sd / math.sqrt(n)
    discordance = (a_only + b_only) / n
    return {
        "episodes": n,
        "diff_points": 100 * mean,
        "ci95": [100 * (mean - Z95 * se), 100 * (mean + Z95 * se)],
        "p": mcnemar_exact(a_only, b_only),
        "a_only": a_only,
        "b_only": b_only,
        "resolvable_points": 100 * (Z95 + Z80) * math.sqrt(discordance / n),
    }


def gate_pass_probability(
    true_points: float,
    discordance: float,
    episodes: int,
    seeds: int,
    *,
    gate_points: float = 5.0,
    seed_spread_points: float = 0.0,
) -> float:
    """Chance that every one of ``seeds`` seeds *measures* a gain of >= ``gate_points``
    over its baseline on ``episodes`` paired walks, when the design's true mean gain is
    ``true_points`` (percentage points of fall rate, positive = fewer falls).

    Each seed's measured difference is taken as normal around its true gain with the
    paired standard error sqrt((D - g^2) / n) (D the share of discordant walks, g the
    gain as a fraction), and seeds' true gains as normal around ``true_points`` with
    sd ``seed_spread_points``; seeds are independent. The measured gain moves on a lattice
    of 100 / n points, so the gate's threshold takes half a step of continuity correction
    (a Monte Carlo of paired outcomes agrees within ~0.02). A gate set at the effect it hopes
    for passes a design that has exactly that effect with probability ~0.5 per seed.

    Raises:
        ValueError: a discordance outside (0, 1], one smaller than the gain it must
            hold, fewer than one episode or seed, or a negative spread.
    """
    g = true_points / 100.0
    if not 0.0 < discordance <= 1.0:
        raise ValueError(f"discordance must be in (0, 1], got {discordance}")
    if discordance < abs(g) - 1e-12:  # a gain of every discordant walk is its limit
        raise ValueError(f"discordance {discordance} cannot hold a gain of {true_points} points")
    if episodes < 1 or seeds < 1:
        raise ValueError(f"need >= 1 episode and seed, got {episodes}, {seeds}")
    if not seed_spread_points >= 0.0:
        raise ValueError(f"seed_spread_points must be >= 0, got {seed_spread_points}")
    se_points = 100.0 * math.sqrt(max(discordance - g * g, 0.0) / episodes)
    sd = math.hypot(se_points, seed_spread_points)
    margin = true_points - gate_points + 50.0 / episodes
    per_seed = float(_st.norm.cdf(margin / sd)) if sd > 0 else float(margin >= 0)
    return per_seed**seeds


def gate_chance(
    counts: Sequence[tuple[int, int, int]],
    seeds: int,
    *,
    gate_episodes: int = 200,
    gate_points: float = 5.0,
) -> dict[str, float | int]:
    """The chance that a fresh run of ``seeds`` seeds, each with exactly the mean gain
    these measured seeds show (no seed-to-seed spread), passes the gate, on
    ``gate_episodes`` walks and on as many walks as the fewest of these were tested on.

    Args:
        counts: per measured seed ``(a_only, b_only, episodes)``: walks only the policy
            fell on, walks only the baseline fell on, paired walks (`paired`'s counts).
        seeds: how many seeds the gate asks to pass.

    Returns:
        ``seeds``, the mean ``discordance`` (share of discordant walks), ``gain_points``
        (mean of 100 (b_only - a_only) / episodes), ``p`` (on ``gate_episodes``),
        ``p_at_test_episodes``, ``episodes`` and ``test_episodes``. A policy that is its
        baseline on every walk (no discordance) cannot gain: both chances are 0.

    Raises:
        ValueError: no counts, or counts that are negative or exceed their episodes.
    """
    if not counts:
        raise ValueError("gate_chance needs the counts of at least one seed")
    for a, b, n in counts:
        if min(a, b) < 0 or n < 1 or a + b > n:
            raise ValueError(f"bad paired counts (a_only, b_only, episodes) = {(a, b, n)}")
    discordance = float(np.mean([(a + b) / n for a, b, n in counts]))
    gain = float(np.mean([100.0 * (b - a) / n for a, b, n in counts]))
    walks = min(n for _, _, n in counts)
    out: dict[str, float | int] = {"seeds": seeds, "discordance": discordance, "gain_points": gain}
    for key, n in (("p", gate_episodes), ("p_at_test_episodes", walks)):
        out[key] = (
            gate_pass_probability(gain, discordance, n, seeds, gate_points=gate_points)
            if discordance > 0
            else 0.0
        )
    out["episodes"], out["test_episodes"] = gate_episodes, walks
    return out


def fieller_ratio(
    x: Sequence[float], y: Sequence[float], *, level: float = 0.95, df: int | None = None
) -> dict[str, float | bool | None]:
    """Fieller's interval for the ratio of two paired means, ``mean(x) / mean(y)``.

    ``x`` and ``y`` are measured on the same units (walks, or seeds): e.g. per walk the
    estimated arm's gain over `none` (1 if `none` fell and it did not, -1 the reverse,
    else 0) and the sensed arm's gain on the same walk. The interval is every ratio r
    whose linear combination ``mean(x) - r mean(y)`` a t (``df`` given) or normal test
    does not reject at ``level``: it accounts for the noise of the denominator and for
    the correlation of x and y, which a delta-method interval around the ratio does not.

    Returns:
        ``ratio`` (None when mean(y) is 0), ``lo`` and ``hi``, and ``bounded``: False when
        mean(y) is not significantly different from 0, so no finite interval holds the
        ratio (``lo``/``hi`` are then None; the data cannot tell the ratio).

    Raises:
        ValueError: unequal or empty inputs, fewer than two units, or a level outside (0, 1).
    """
    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size < 2:
        raise ValueError(f"need two equal 1-d samples of >= 2 units, got {a.shape}, {b.shape}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    n = a.size
    q = _st.t.ppf(0.5 + level / 2, df) if df is not None else _st.norm.ppf(0.5 + level / 2)
    mx, my = float(a.mean()), float(b.mean())
    cov = np.cov(a, b, ddof=1) / n  # variances and covariance of the two means
    vxx, vxy, vyy = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
    ratio = mx / my if my != 0 else None
    # (mx - r my)^2 <= q^2 (vxx - 2 r vxy + r^2 vyy): a r^2 - 2 b r + c <= 0
    qa, qb, qc = my * my - q * q * vyy, mx * my - q * q * vxy, mx * mx - q * q * vxx
    disc = qb * qb - qa * qc
    if qa <= 0 or disc < 0:
        return {"ratio": ratio, "lo": None, "hi": None, "bounded": False}
    root = math.sqrt(disc)
    lo, hi = (qb - root) / qa, (qb + root) / qa
    return {"ratio": ratio, "lo": float(lo), "hi": float(hi), "bounded": True}
