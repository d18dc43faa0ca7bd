"""The feedback experiment: statistics, controllers against the simulator's truth, the run."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from training.config import TaskConfig
from training.controllers import CopFeedbackStabiliser, ImuAnkleStabiliser, ZeroAction
from training.envs import make_env
from training.stats import (
    fieller_ratio,
    gate_chance,
    gate_pass_probability,
    mcnemar_exact,
    paired,
    wilson,
)


def test_wilson_interval_matches_the_closed_form():
    # 5 of 10: the textbook Wilson interval (e.g. Agresti & Coull 1998)
    lo, hi = wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.1611, abs=1e-4)
    assert wilson(20, 20)[1] == 1.0
    with pytest.raises(ValueError, match="falls"):
        wilson(11, 10)


def test_mcnemar_is_the_binomial_tail_of_the_discordant_pairs():
    assert mcnemar_exact(1, 9) == pytest.approx(2 * 11 / 1024)  # 2 P(X <= 1), X ~ B(10, 1/2)
    assert mcnemar_exact(4, 4) == 1.0 and mcnemar_exact(0, 0) == 1.0


def test_paired_difference_uses_only_what_differs():
    a = [True] * 30 + [False] * 70
    b = [True] * 10 + [False] * 20 + [False] * 60 + [True] * 10  # 20 a-only, 10 b-only
    res = paired(a, b)
    assert res["diff_points"] == pytest.approx(10.0)
    assert (res["a_only"], res["b_only"]) == (20, 10)
    d = np.array(a, float) - np.array(b, float)
    half = 1.959964 * d.std(ddof=1) / 10
    assert res["ci95"] == pytest.approx([10 - 100 * half, 10 + 100 * half], abs=1e-3)
    assert res["p"] == pytest.approx(mcnemar_exact(20, 10))
    # 30% discordant pairs in 100 episodes resolve ~15 points
    assert res["resolvable_points"] == pytest.approx(100 * 2.8016 * np.sqrt(0.3 / 100), rel=1e-3)


@pytest.mark.parametrize(
    ("gain", "discordance", "episodes", "seeds", "spread"),
    [
        (5.0, 0.085, 200, 1, 0.0),
        (7.0, 0.085, 200, 3, 0.0),
        (4.2, 0.085, 200, 3, 1.8),
        (3.0, 0.07, 200, 1, 0.0),
        (6.0, 0.12, 100, 2, 1.0),
    ],  # fmt: skip
)
def test_gate_pass_probability_matches_simulated_paired_walks(
    gain, discordance, episodes, seeds, spread
):
    # independent truth: draw each seed's true gain, then its walks' discordant pairs
    # (policy-only falls with probability (D - g) / 2, baseline-only (D + g) / 2), and
    # count the replicates where every seed nets >= 5 points of saved walks
    rng = np.random.default_rng(7)
    reps = 40_000
    g = np.clip(
        (gain + spread * rng.standard_normal((reps, seeds))) / 100, -discordance, discordance
    )
    p_a, p_b = (discordance - g) / 2, (discordance + g) / 2
    a_only = rng.binomial(episodes, p_a)
    b_only = rng.binomial(episodes - a_only, p_b / (1 - p_a))
    simulated = (100 * (b_only - a_only) / episodes >= 5 - 1e-9).all(axis=1).mean()
    got = gate_pass_probability(gain, discordance, episodes, seeds, seed_spread_points=spread)
    assert got == pytest.approx(simulated, abs=0.015)


def test_gate_pass_probability_rejects_impossible_inputs():
    assert gate_pass_probability(9.0, 0.1, 10**6, 3) == pytest.approx(1.0)
    # a policy that saves every discordant walk: gain == discordance, up to rounding
    for falls in (13, 26, 52, 71, 103, 104, 125, 142, 143):
        gain = 100 * (falls / 600)
        assert 0.0 <= gate_pass_probability(gain, falls / 600, 600, 3) <= 1.0
    assert gate_pass_probability(1.0, 0.1, 10**6, 3) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="discordance"):
        gate_pass_probability(5.0, 0.0, 200, 3)
    with pytest.raises(ValueError, match="cannot hold"):
        gate_pass_probability(12.0, 0.1, 200, 3)
    with pytest.raises(ValueError, match="episode and seed"):
        gate_pass_probability(5.0, 0.1, 200, 0)
    with pytest.raises(ValueError, match="seed_spread_points"):
        gate_pass_probability(5.0, 0.1, 200, 3, seed_spread_points=-1.0)


def test_gate_chance_pools_the_seeds_counts():
    # two seeds: 4 / 50 and 8 / 37 discordant walks of 600 -> mean gain 6.25 points
    got = gate_chance([(4, 50, 600), (8, 37, 600)], 3)
    assert got["gain_points"] == pytest.approx(100 * ((50 - 4) + (37 - 8)) / 1200)
    assert got["discordance"] == pytest.approx((54 + 45) / 1200)
    assert (got["episodes"], got["test_episodes"], got["seeds"]) == (200, 600, 3)
    assert got["p"] == pytest.approx(gate_pass_probability(6.25, 99 / 1200, 200, 3))
    # more walks measure the same gain more precisely: above the gate, a better chance
    assert got["p_at_test_episodes"] > got["p"]
    # a policy that is its baseline on every walk cannot pass
    assert gate_chance([(0, 0, 200)], 3)["p"] == 0.0
    with pytest.raises(ValueError, match="at least one seed"):
        gate_chance([], 3)
    with pytest.raises(ValueError, match="bad paired counts"):
        gate_chance([(150, 60, 200)], 3)


def test_fieller_ratio_reduces_to_the_plain_interval_for_an_exact_denominator():
    # y known exactly (no variance): the interval is mean(x) / mean(y) +- z se(x) / mean(y)
    x = np.array([1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0])
    y = np.full(8, 2.0)
    se = x.std(ddof=1) / np.sqrt(8)
    got = fieller_ratio(x, y)
    assert got["bounded"] and got["ratio"] == pytest.approx(x.mean() / 2)
    assert got["lo"] == pytest.approx((x.mean() - 1.959964 * se) / 2, rel=1e-6)
    assert got["hi"] == pytest.approx((x.mean() + 1.959964 * se) / 2, rel=1e-6)
    # a t quantile widens it
    assert fieller_ratio(x, y, df=7)["hi"] > got["hi"]


def test_fieller_ratio_covers_the_true_ratio_of_simulated_paired_walks():
    # independent truth: per walk, `none` falls with 14%; arm s saves half of its falls,
    # arm e 40%, each spoils 1% of its survivals; true ratio of their mean gains is known
    rng = np.random.default_rng(3)
    pn, n, reps = 0.14, 600, 300
    true = (pn * 0.4 - (1 - pn) * 0.01) / (pn * 0.5 - (1 - pn) * 0.01)
    covered = 0
    for _ in range(reps):
        none = rng.random(n) < pn
        s = np.where(none, rng.random(n) < 0.5, rng.random(n) < 0.01)
        e = np.where(none, rng.random(n) < 0.6, rng.random(n) < 0.01)
        got = fieller_ratio(none.astype(float) - e, none.astype(float) - s)
        covered += (not got["bounded"]) or got["lo"] <= true <= got["hi"]
    assert covered / reps == pytest.approx(0.95, abs=0.03)


def test_fieller_ratio_says_when_the_denominator_cannot_be_told_from_zero():
    # the sensed arm gains nothing measurable: no finite interval holds the ratio
    y = np.array([1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0])
    got = fieller_ratio(np.ones(8), y)
    assert not got["bounded"] and got["lo"] is None and got["ratio"] is None
    with pytest.raises(ValueError, match="2 units"):
        fieller_ratio([1.0], [1.0])
    with pytest.raises(ValueError, match="level"):
        fieller_ratio([1.0, 0.0], [1.0, 1.0], level=1.0)


def _task(**kw) -> TaskConfig:
    base = dict(gravity_source="imu", attitude_kp=0.1, max_episode_steps=150,
                push_window_s=(0.6, 0.8), sensor_noise="ideal")  # fmt: skip
    base.update(kw)
    return dataclasses.replace(TaskConfig(), **base)


def test_imu_stabiliser_reads_the_true_tilt():
    """Its pitch and roll (from the Mahony filter) follow the simulated trunk's."""
    env = make_env("none", _task())
    ctrl = ImuAnkleStabiliser(env, kp=1.0, kd_s=0.0)
    obs, _ = env.reset(seed=3)
    errs = []
    for _ in range(150):
        obs, _, term, trunc, info = env.step(ctrl(obs))
        w, x, y, z = info["truth"]["base_quat"][-1]
        g = -np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
        true = np.array([np.arctan2(g[0], -g[2]), np.arctan2(-g[1], -g[2])])
        errs.append(ctrl.tilt_offsets(obs) - true)
        if term or trunc:
            break
    env.close()
    assert np.degrees(np.sqrt(np.mean(np.square(errs), axis=0))).max() < 0.3


def test_imu_stabiliser_needs_the_imu_attitude():
    env = make_env("none", _task(gravity_source="truth"))
    with pytest.raises(ValueError, match="gravity_source='imu'"):
        ImuAnkleStabiliser(env)
    with pytest.raises(ValueError, match="force condition"):
        CopFeedbackStabiliser(make_env("none", _task()))


def test_zmp_from_ideal_sensors_is_the_true_zmp():
    """With ideal load cells the measured ZMP is the one of the simulator's foot wrenches."""
    import gymnasium as gym

    from training.actions import FootstepAnkleTask
    from training.envs import env_kwargs
    from wrappers import ForceSensorModel

    kw = env_kwargs("sensed", _task())
    base = gym.make("wrappers:SuralpWalkSensedForces-v0", sensor_model=ForceSensorModel(), **kw)
    env = FootstepAnkleTask(base, gravity_source="imu", attitude_kp=0.1)
    ctrl = CopFeedbackStabiliser(env, kz_rad_per_m=0.0)
    obs, _ = env.reset(seed=1)
    inner = env.unwrapped
    errs = []
    for _ in range(100):
        obs, _, term, trunc, info = env.step(ctrl(obs))
        tr = info["truth"]
        fz = tr["foot_force_in_world"][-1, :, 2]
        if term or trunc:
            break
        if fz.sum() < 100:
            continue
        # truth: each foot's CoP at the foot's real position (world), weighted by F_z
        cop = tr["cop_in_foot"][-1].reshape(2, 2)
        zmp_true = (fz[:, None] * (tr["foot_pos"][-1, :, :2] + cop)).sum(0) / fz.sum()
        k = inner.plan.index(inner.time_s)
        errs.append(ctrl.zmp_error(obs) + inner.plan.zmp_ref[k] - zmp_true)
    env.close()
    # the controller puts each CoP at the planned foot position; the real feet are
    # within a few mm of it (soft-contact creep), the corner weighting is the wrench's
    assert len(errs) > 50
    assert np.abs(errs).max() < 0.01


def test_controllers_act_only_through_the_ankles():
    env = make_env("sensed", _task())
    obs, _ = env.reset(seed=0)
    for ctrl in (
        ZeroAction(env),
        ImuAnkleStabiliser(env),
        CopFeedbackStabiliser(env, kz_rad_per_m=-0.5),
    ):
        ctrl.reset()
        a = ctrl(obs)
        assert a.shape == (4,) and a.dtype == np.float32
        assert np.array_equal(a[:2], [0, 0]) and np.all(np.abs(a) <= 1)
    env.close()


@pytest.mark.slow
def test_quick_experiment_writes_a_consistent_report(tmp_path):
    from training.tools.feedback_experiment import main

    out = tmp_path / "fb"
    assert main(["--preset", "quick", "--out", str(out), "--workers", "2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["arms"]) == {
        "walker", "imu-ankle", "cop-sensed", "cop-estimated-effort-aware", "cop-estimated-paper",
    }  # fmt: skip
    for arm in summary["arms"].values():
        assert arm["kind"] == "controller" and arm["episodes"] == 3
        lo, hi = arm["ci95"]
        assert lo <= arm["fall_rate"] <= hi
    assert {p["episodes"] for p in summary["paired"]} == {3}
    assert (out / "results.md").exists() and (out / "fall_rates.png").exists()
    from PIL import Image

    gif = Image.open(out / "media" / "all_arms.gif")
    gif.seek(1)
    assert gif.info["duration"] == 80  # ms: 8 control steps of 10 ms, real time
    assert [m["arm"] for m in summary["media"]] == list(summary["arms"])
    # every arm met the same pushes: pairing reaches the episode records
    rows = {}
    for path in (out / "episodes").rglob("test-*.json"):
        doc = json.loads(path.read_text())
        rows.setdefault(doc["arm"], []).extend(doc["rows"])
    pushes = {
        a: sorted((r["seed"], tuple(r["push_force_n"])) for r in rs) for a, rs in rows.items()
    }
    assert len({tuple(v) for v in pushes.values()}) == 1
    # a second run resumes: nothing is recomputed, the summary is the same
    before = (out / "summary.json").read_text()
    assert main(["--preset", "quick", "--out", str(out), "--workers", "1"]) == 0
    after = json.loads((out / "summary.json").read_text())
    assert after["arms"] == json.loads(before)["arms"]
