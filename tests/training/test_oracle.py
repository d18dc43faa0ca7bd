"""The hindsight oracle (`training.oracle`, `training.tools.rl_oracle`)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from oracle_cases import HARD, SEQ, B

from training.experiment import ARM, PRESETS, make_arm_env, run_episode
from training.oracle import (
    ALPHAS,
    ResidualSequence,
    ablations,
    cem_rescue,
    rollout,
    smallest_rescue,
    snapshot_at_push,
    survival_under_noise,
)
from training.tools import rl_oracle


@pytest.fixture(scope="module")
def arm():
    return make_arm_env(ARM["imu-ankle"], HARD, B)


def _seed(env, ctrl, fell: bool) -> tuple[int, dict]:
    for seed in range(1_000_000, 1_000_020):
        rec = run_episode(env, ctrl, seed)
        if rec["fell"] == fell:
            return seed, rec
    raise AssertionError(f"no seed with fell={fell} in 20")


@pytest.mark.parametrize("fell", [True, False])
def test_a_zero_residual_from_the_snapshot_replays_the_uninterrupted_episode(arm, fell):
    """The snapshot holds everything that decides the episode (MuJoCo state, filters,
    random streams): with no residual it ends exactly as the episode run straight through."""
    env, ctrl = arm
    seed, rec = _seed(env, ctrl, fell)
    snap = snapshot_at_push(env, ctrl, seed)
    assert snap is not None and snap.push_start_s == rec["push_start_s"]
    end_fell, end_t = rollout(snap, ctrl, np.zeros(SEQ.shape), SEQ)
    assert end_fell == fell
    if fell:
        assert end_t == pytest.approx(rec["fall_time_s"], abs=1e-9)
    else:  # the walk runs to its step cap, as it did straight through (10 ms steps)
        assert end_t == pytest.approx(rec["steps"] * 0.01, abs=1e-9)
    # twice from the same snapshot: the same end (the snapshot is not consumed)
    assert rollout(snap, ctrl, np.zeros(SEQ.shape), SEQ) == (end_fell, end_t)


def test_with_step_timing_a_zero_residual_still_replays_the_episode(arm):
    """In a `StepTimingTask` env the sequences have a fifth component (the clock rate);
    (b) acts with its four and a zero residual leaves the walk as (b) walked it."""
    from training.timing import StepTimingTask

    env, ctrl = make_arm_env(ARM["imu-ankle"], HARD, B)
    timed = StepTimingTask(env)
    seed, rec = _seed(env, ctrl, True)
    seq5 = ResidualSequence(segments=4, segment_s=0.2, dims=5)

    def ctrl5(obs):  # (b) on the task's observation (the lead appended last)
        return ctrl(obs[:-1])

    snap = snapshot_at_push(timed, ctrl5, seed)
    fell, t = rollout(snap, ctrl5, np.zeros(seq5.shape), seq5)
    assert fell and t == pytest.approx(rec["fall_time_s"], abs=1e-9)
    late = np.zeros(seq5.shape)
    late[:, 4] = -1.0  # the clock held back 0.2 s: a different walk
    assert rollout(snap, ctrl5, late, seq5) != (fell, t)


def test_a_residual_acts_in_its_window_and_nowhere_before(arm):
    """A residual only in window 2 (0.4-0.6 s after the push's onset): the actions equal
    (b)'s in every other step, the walk is (b)'s to the bit until the window opens, and the
    simulated robot is elsewhere once it has acted."""
    env, ctrl = arm
    seed, _ = _seed(env, ctrl, True)
    snap = snapshot_at_push(env, ctrl, seed)
    r = np.zeros(SEQ.shape)
    r[2] = [0.5, -0.5, 0.5, -0.5]
    plain, moved = [], []
    rollout(snap, ctrl, np.zeros(SEQ.shape), SEQ, trace=plain)
    rollout(snap, ctrl, r, SEQ, trace=moved)
    opens = snap.push_start_s + 2 * SEQ.segment_s
    closes = opens + SEQ.segment_s
    before = [i for i, (t, _, _) in enumerate(moved) if t < opens - 1e-9]
    inside = [i for i, (t, _, _) in enumerate(moved) if opens - 1e-9 <= t < closes - 1e-9]
    assert len(before) == 40 and len(inside) == 20  # 10 ms control steps
    for i in before:
        np.testing.assert_array_equal(moved[i][1], plain[i][1])
        np.testing.assert_array_equal(moved[i][2], plain[i][2])
    # inside the window the action is (b)'s own on this walk plus r[2], clipped
    t, a, _ = moved[inside[0]]
    np.testing.assert_array_equal(a, np.clip(plain[inside[0]][1] + r[2], -1.0, 1.0))
    assert np.abs(moved[inside[-1]][2] - plain[inside[-1]][2]).max() > 1e-4


def test_the_search_reports_what_a_re_roll_confirms(arm):
    """Whatever the search claims (a rescue, or the latest fall it found) holds when the
    returned residual is rolled out again, independently of the search."""
    env, ctrl = arm
    seed, rec = _seed(env, ctrl, True)
    snap = snapshot_at_push(env, ctrl, seed)
    found = cem_rescue(
        snap, ctrl, SEQ, np.random.default_rng(0), population=6, elites=2, iterations=2
    )
    assert 1 <= found["rollouts"] <= 12
    fell, t = rollout(snap, ctrl, np.array(found["residual"]), SEQ)
    assert fell == (not found["rescued"])
    if fell:
        assert t == found["fall_time_s"]
    alive = survival_under_noise(
        snap, ctrl, SEQ, np.array(found["residual"]), 0.0, 2, np.random.default_rng(1)
    )
    assert alive == (2 if found["rescued"] else 0)  # no noise: the same outcome twice


@pytest.fixture(scope="module")
def rescued(arm):
    """A walk (b) falls on, its snapshot and the first survivor of a small search."""
    env, ctrl = arm
    seed, _ = _seed(env, ctrl, True)
    snap = snapshot_at_push(env, ctrl, seed)
    found = cem_rescue(
        snap, ctrl, SEQ, np.random.default_rng([seed, 7]), population=4, elites=2, iterations=1
    )
    assert found["rescued"]  # as in test_distil's small collect
    return snap, np.array(found["residual"])


SHRINK = {"population": 6, "elites": 2, "iterations": 2}


def test_the_smallest_rescue_survives_and_is_no_larger_than_the_first(arm, rescued):
    """Rolled out again from the snapshot the shrunk residual does not fall; its rms
    (recomputed here) is at most the first survivor's and at most the grid's scaled copy;
    every smaller scale on the grid falls when rolled out; the rollouts add up."""
    env, ctrl = arm
    snap, first = rescued
    small = smallest_rescue(snap, ctrl, SEQ, np.random.default_rng(5), first, **SHRINK)
    r = np.array(small["residual"])
    assert r.shape == SEQ.shape
    assert rollout(snap, ctrl, r, SEQ)[0] is False
    first_rms = float(np.sqrt(np.mean(first**2)))
    assert small["rms"] == pytest.approx(np.sqrt(np.mean(r**2)), abs=1e-15)
    assert small["rms_found"] == pytest.approx(first_rms, abs=1e-15)
    assert small["rms"] <= small["alpha"] * first_rms + 1e-12 <= first_rms + 1e-12
    assert 0.0 < small["alpha"] <= 1.0  # alpha 0 is (b) alone, which falls here
    smaller = [a for a in ALPHAS if a < small["alpha"]]
    assert all(rollout(snap, ctrl, a * first, SEQ)[0] for a in smaller)
    assert small["rollouts_alpha"] == len(smaller) + 1
    assert small["rollouts"] == small["rollouts_alpha"] + 2 * 6
    assert len(small["rms_rounds"]) == 2
    assert small["rms_rounds"][-1] == small["rms"]
    assert all(b <= a for a, b in zip(small["rms_rounds"], small["rms_rounds"][1:], strict=False))


def test_the_smallest_rescue_is_the_same_for_the_same_stream(arm, rescued):
    env, ctrl = arm
    snap, first = rescued
    a = smallest_rescue(snap, ctrl, SEQ, np.random.default_rng(9), first, **SHRINK)
    b = smallest_rescue(snap, ctrl, SEQ, np.random.default_rng(9), first, **SHRINK)
    assert a == b


def test_a_walk_b_survives_shrinks_to_zero_and_a_faller_is_refused(arm, rescued):
    """On a walk (b) survives, any survivor shrinks to the zero residual (alpha 0, one
    rollout, the straight run); a starting residual that does not save its walk is refused."""
    env, ctrl = arm
    seed, _ = _seed(env, ctrl, False)
    snap = snapshot_at_push(env, ctrl, seed)
    start = np.random.default_rng(3).uniform(-0.4, 0.4, SEQ.shape)
    small = smallest_rescue(snap, ctrl, SEQ, np.random.default_rng(0), start, **SHRINK)
    assert small["alpha"] == 0.0 and small["rms"] == 0.0 and small["rollouts"] == 1
    assert not np.any(small["residual"]) and small["rms_rounds"] == []
    falling, _ = rescued
    with pytest.raises(ValueError, match="does not save"):
        smallest_rescue(
            falling, ctrl, SEQ, np.random.default_rng(0), np.zeros(SEQ.shape), alphas=(0.5,)
        )
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        smallest_rescue(falling, ctrl, SEQ, np.random.default_rng(0), start, alphas=(1.5,))


def test_bad_residuals_and_search_settings_are_refused(arm):
    env, ctrl = arm
    seed, _ = _seed(env, ctrl, True)
    snap = snapshot_at_push(env, ctrl, seed)
    with pytest.raises(ValueError, match="shape"):
        rollout(snap, ctrl, np.zeros((3, 4)), SEQ)
    with pytest.raises(ValueError, match="finite"):
        rollout(snap, ctrl, np.full(SEQ.shape, np.nan), SEQ)
    with pytest.raises(ValueError, match="elites"):
        cem_rescue(snap, ctrl, SEQ, np.random.default_rng(0), population=2, elites=3)
    with pytest.raises(ValueError, match="segments"):
        ResidualSequence(segments=0)


def test_summary_counts_rescues_and_robust_rescues():
    push = {"push_start_s": 2.0, "push_force_n": [0.0, 300.0, 0.0], "swing_at_push": 1}
    rows = [
        {"fell": True, "fall_time_s": 4.0, **push,
         "search": {"rescued": True, "rollouts": 3, "robust_alive": 5,
                    "residual": [[0.0, 0.5, 0.0, 0.0]] * 3,
                    "ablations": {"only-step-x": True, "drop-step-x": False}}},
        {"fell": True, "fall_time_s": 3.0, **push,
         "search": {"rescued": True, "rollouts": 4, "robust_alive": 4,
                    "residual": [[0.0, -0.5, 0.0, 0.0]] * 3}},
        {"fell": True, "fall_time_s": 2.5, **push, "search": {"rescued": False, "rollouts": 9}},
        {"fell": False, "harm": {"0.1": 1}},
        {"fell": False, "harm": {"0.1": 0}},
    ]  # fmt: skip
    s = rl_oracle.summarise(rows, robust_draws=10, harm_draws=2)
    assert s["imu-ankle"]["falls"] == 3
    assert s["oracle"]["falls"] == 1  # both rescues count
    assert s["robust-oracle"]["falls"] == 2  # 4 of 10 noisy re-rolls is not half
    assert s["oracle"]["vs_imu_ankle"]["diff_points"] == pytest.approx(-40.0)
    assert s["rollouts"] == 16
    assert s["harm"]["0.1"]["falls"] == 1 and s["harm"]["0.1"]["draws"] == 4
    # only the robust rescue enters the ablation counts and the push-frame statistics
    assert s["ablations"] == {"rescues": 1, "only-step-x": 1, "drop-step-x": 0}
    assert s["push_frame"]["rescues"] == 1
    assert s["push_frame"]["mean"][0] == pytest.approx(0.5)  # a footstep along the +y push
    assert s["push_frame"]["positive"][0] == 1
    assert s["rescues_alive_under_noise"] == pytest.approx(0.9)
    assert s["fall_after_push_s"] == {"rescued": [1.0, 2.0], "not_rescued": [0.5]}


def test_push_frame_projects_onto_the_push():
    r = [[0.2, 0.3, 0.1, 0.1], [0.2, 0.3, 0.1, 0.1]]
    # along +x: the footstep's x is along, its y across (+90 deg: +y); (b) answers a
    # lean along +x with +pitch, so pitch is "ankle along"; -roll is "ankle across"
    assert rl_oracle.push_frame(r, [100.0, 0.0, 0.0], 0) == pytest.approx([0.2, 0.3, 0.1, -0.1])
    # along -y: the footstep's -y is along, its +x across; (pitch, -roll) . (0, -1) = roll
    assert rl_oracle.push_frame(r, [0.0, -100.0, 0.0], 1) == pytest.approx([-0.3, 0.2, 0.1, 0.1])
    # the clock: + hurries a step the push points toward (left foot swinging, push +y)
    r5 = [[0.0, 0.0, 0.0, 0.0, 0.4]] * 2
    assert rl_oracle.push_frame(r5, [0.0, 100.0, 0.0], 1)[4] == pytest.approx(0.4)
    assert rl_oracle.push_frame(r5, [0.0, 100.0, 0.0], 0)[4] == pytest.approx(-0.4)
    assert rl_oracle.push_frame(r5, [0.0, 100.0, 0.0], -1)[4] == 0.0


def test_ablations_zero_exactly_the_parts_they_name(arm):
    """A residual on one component only: keeping that component is the whole residual's
    walk, dropping it is the unmodified walk (the episode run straight through)."""
    env, ctrl = arm
    seed, rec = _seed(env, ctrl, True)
    snap = snapshot_at_push(env, ctrl, seed)
    r = np.zeros(SEQ.shape)
    r[:, 1] = 0.8  # footstep y only
    whole = not rollout(snap, ctrl, r, SEQ)[0]
    abl = ablations(snap, ctrl, SEQ, r)
    assert abl["only-step-y"] == whole
    assert abl["drop-step-y"] is False  # = the straight run, which falls
    assert abl["only-step-x"] is False and abl["drop-step-x"] == whole
    assert set(abl) >= {"only-windows-0-1", "only-windows-3-4"}
    assert abl["negated"] == (not rollout(snap, ctrl, -r, SEQ)[0])
    assert abl["reversed"] == whole  # constant over its windows: reversing changes nothing


def test_a_search_on_a_falling_walk_end_to_end(arm, monkeypatch):
    """The tool's worker on a walk (b) falls on: a search, and for a rescue its noisy
    re-rolls and ablations; the summary of that row agrees with it."""
    monkeypatch.setitem(rl_oracle.PRESETS, "hard", HARD)
    monkeypatch.setattr(rl_oracle, "_ENV", {})  # the worker's env cache, dropped afterwards
    env, ctrl = arm
    seed, rec = _seed(env, ctrl, True)
    job = {"preset": "hard", "action": "footstep-ankle", "segments": 4, "segment_s": 0.2,
           "cem": {"population": 8, "elites": 2, "iterations": 3, "std0": 0.5},
           "robust_std": 0.1, "robust_draws": 2, "harm_std": [0.1], "harm_draws": 1,
           "ablate": True, "seed": seed, "harm": False}  # fmt: skip
    row = rl_oracle.episode_job(job)
    assert row["fell"] and row["fall_time_s"] == rec["fall_time_s"]
    assert row["swing_at_push"] in (-1, 0, 1)
    search = row["search"]
    assert 1 <= search["rollouts"] <= 24
    if search["rescued"]:
        assert 0 <= search["robust_alive"] <= 2 and "negated" in search["ablations"]
    s = rl_oracle.summarise([row], robust_draws=2, harm_draws=1)
    assert s["oracle"]["falls"] == (0 if search["rescued"] else 1)


def test_the_tool_writes_its_document(tmp_path, capsys):
    out = tmp_path / "oracle.json"
    code = rl_oracle.main(
        ["--preset", "quick", "--seeds", "select", "--episodes", "2", "--workers", "1",
         "--harm-episodes", "1", "--harm-draws", "1", "--harm-std", "0.5", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["seeds"] == [1_000_000, 1_000_001] and len(doc["episodes"]) == 2
    assert sum("harm" in r for r in doc["episodes"]) <= 1
    assert "| imu-ankle |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        rl_oracle.main(["--elites", "30", "--population", "4"])


def test_the_tool_searches_timing_and_hip_with_b_unchanged(tmp_path, monkeypatch):
    """Through the tool, on walks (b) falls on: in a `StepTimingTask` env (b) with the clock
    left at 0, and in a `TrunkTiltTask` env (b) on the legs' frame with the trunk left
    upright, falls on the same walks at the same times as in the task, and the searches
    run over five and six components."""
    monkeypatch.setitem(rl_oracle.PRESETS, "hard", HARD)  # the fork workers inherit it
    docs = {}
    for action in ("footstep-ankle", "timing", "hip"):
        out = tmp_path / f"{action}.json"
        args = ["--preset", "hard", "--seeds", "select", "--episodes", "3", "--workers", "1",
                "--harm-episodes", "0", "--population", "2", "--elites", "1",
                "--iterations", "1", "--segments", "4", "--action", action,
                "--out", str(out)]  # fmt: skip
        assert rl_oracle.main(args) == 0
        docs[action] = json.loads(out.read_text())
    plain = docs["footstep-ankle"]["episodes"]
    assert any(r["fell"] for r in plain)  # the check below is about falling walks too
    for action, dims in (("timing", 5), ("hip", 6)):
        assert docs[action]["action"] == action
        rows = docs[action]["episodes"]
        assert [(r["fell"], r["fall_time_s"]) for r in rows] == [
            (r["fell"], r["fall_time_s"]) for r in plain
        ]
        for r in rows:
            if r["fell"]:
                assert np.array(r["search"]["residual"]).shape == (4, dims)


@pytest.mark.parametrize("direction", [(1, 0), (-1, 0), (0, 1), (0, -1), (0.7, 0.7)])
def test_ankle_along_the_push_is_the_way_b_itself_answers_a_shove(direction):
    """The push frame's "ankle along" sign convention checked against (b)'s own behaviour:
    shove the walking robot's trunk (0.3 m/s along ``direction``) and project (b)'s ankle
    actions of the next 0.2 s: they point along the shove."""
    calm = dataclasses.replace(
        PRESETS["quick"], task_overrides=(("max_episode_steps", 250), ("pushes_per_episode", 0))
    )
    env, ctrl = make_arm_env(ARM["imu-ankle"], calm, B)
    obs, _ = env.reset(seed=3)
    for _ in range(100):
        obs, *_ = env.step(ctrl(obs))
    env.unwrapped.data.qvel[0:2] += 0.3 * np.asarray(direction)
    acts = []
    for _ in range(20):
        a = ctrl(obs)
        acts.append(a)
        obs, *_ = env.step(a)
    ankle = np.mean(acts, axis=0)[2:4]
    push = [100.0 * direction[0], 100.0 * direction[1], 0.0]
    along, across = rl_oracle.push_frame([[0.0, 0.0, *ankle]] * 2, push, 0)[2:4]
    assert along > 0.2
    if 0 in direction:
        assert along > abs(across)
