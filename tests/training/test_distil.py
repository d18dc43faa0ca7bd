"""Distilling the oracle by behaviour cloning (`training.distil`, `training.tools.rl_distil`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from oracle_cases import HARD, SEQ, B

from training.distil import DistilledResidual, FittedNet, fit_mlp, record_pairs
from training.distil_data import PairSet
from training.experiment import ARM, make_arm_env, run_episode
from training.oracle import rollout, snapshot_at_push
from training.residual import task_index
from training.tools import rl_distil

STEP_S = 0.01  # the task's control step


@pytest.fixture(scope="module")
def arm():
    env, ctrl = make_arm_env(ARM["imu-ankle"], HARD, B)
    common, force = task_index(env)
    return env, ctrl, np.concatenate([common, force])


def _seed(env, ctrl, fell: bool) -> int:
    for seed in range(1_000_000, 1_000_020):
        if run_episode(env, ctrl, seed)["fell"] == fell:
            return seed
    raise AssertionError(f"no seed with fell={fell} in 20")


def _residual() -> np.ndarray:
    return np.random.default_rng(3).uniform(-0.4, 0.4, SEQ.shape)


def test_recorded_pairs_replay_the_walk_bit_for_bit(arm):
    """The pairs are what a straight run of the walk sees and adds: from reset, (b) to
    the push's onset, then (b) + each recorded residual, clipped: the observations equal
    the recorded ones to the bit, and the residuals are the sequence's window by window
    (20 control steps per 0.2 s window)."""
    env, ctrl, cols = arm
    seed = _seed(env, ctrl, True)
    snap = snapshot_at_push(env, ctrl, seed)
    r = _residual()
    obs_rec, res_rec = record_pairs(snap, ctrl, r, SEQ, cols)
    fell, end_s = rollout(snap, ctrl, r, SEQ)
    n_steps = round((min(end_s, snap.push_start_s + SEQ.horizon_s) - snap.push_start_s) / STEP_S)
    assert len(obs_rec) == n_steps > 20 and obs_rec.dtype == np.float32
    np.testing.assert_array_equal(res_rec, r[np.arange(n_steps) // 20])
    obs, info = env.reset(seed=seed)
    onset = info["pushes"][0][0]
    inner = env.unwrapped
    while inner.time_s + 1e-9 < onset:
        obs, *_ = env.step(ctrl(obs))
    for k in range(n_steps):
        np.testing.assert_array_equal(obs[cols], obs_rec[k])
        obs, *_ = env.step(np.clip(ctrl(obs) + res_rec[k], -1.0, 1.0).astype(np.float32))
    # a zero sequence on a walk (b) survives: every window's steps, zero targets
    calm = _seed(env, ctrl, False)
    obs0, res0 = record_pairs(snapshot_at_push(env, ctrl, calm), ctrl, np.zeros(SEQ.shape), SEQ,
                              cols)  # fmt: skip
    assert len(obs0) == round(SEQ.horizon_s / STEP_S) and not res0.any()


def _constant_net(cols: np.ndarray, value: float) -> FittedNet:
    net = FittedNet.zeros(cols)
    with torch.no_grad():
        net.net[-1].bias.fill_(value)
    return net


def _trace(env, ctrl, seed: int) -> tuple[dict, np.ndarray]:
    rec = run_episode(env, ctrl, seed)
    return rec, env.unwrapped.data.qpos.copy()


def test_a_zero_net_or_scale_0_is_b_to_the_bit(arm):
    """(b) + a net that predicts 0, and (b) + any net at scale 0, walk exactly as (b)
    does on a falling walk: the same fall time and the same final MuJoCo state."""
    env, ctrl, cols = arm
    seed = _seed(env, ctrl, True)
    b_rec, b_q = _trace(env, ctrl, seed)
    torch.manual_seed(0)
    random_net = FittedNet(torch.nn.Sequential(torch.nn.Linear(cols.size, 4)),
                           np.zeros(cols.size), np.ones(cols.size), (), cols)  # fmt: skip
    assert np.abs(random_net.predict(np.ones(cols.size))).max() > 0.01
    for fitted, scale in ((FittedNet.zeros(cols), 1.0), (random_net, 0.0)):
        rec, q = _trace(env, DistilledResidual(env, ctrl, fitted, scale), seed)
        assert rec == b_rec
        np.testing.assert_array_equal(q, b_q)
    # and a net that acts moves the walk
    rec, q = _trace(env, DistilledResidual(env, ctrl, random_net, 1.0), seed)
    assert np.abs(q - b_q).max() > 1e-3


def test_the_push_gate_acts_exactly_inside_its_window(arm):
    """With a net that predicts 0.5 everywhere and a 0.3 s push gate, the action is (b)'s
    plus 0.5 x scale at the 30 control steps from the push's onset (from reset's info, not
    the controller's reading of the schedule), and (b)'s own at every other step."""
    env, ctrl, cols = arm
    seed = _seed(env, ctrl, False)
    dist = DistilledResidual(env, ctrl, _constant_net(cols, 0.5), 0.6, "push", window_s=0.3)
    obs, info = env.reset(seed=seed)
    dist.reset()
    onset = info["pushes"][0][0]
    inner = env.unwrapped
    inside, outside = [], 0
    while True:
        t, base, a = inner.time_s, ctrl(obs), dist(obs)
        if onset - 1e-9 <= t < onset + 0.3 - 1e-9:
            inside.append(t)
            want = np.clip(base.astype(np.float64) + 0.3, -1.0, 1.0).astype(np.float32)
            np.testing.assert_array_equal(a, want)
            assert dist.last_residual == pytest.approx([0.3] * 4)
        else:
            outside += 1
            np.testing.assert_array_equal(a, base)
            assert not dist.last_residual.any()
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    assert len(inside) == 30 and inside[0] == pytest.approx(onset, abs=1e-9) and outside > 30
    assert dist.acting_steps == 30
    np.testing.assert_allclose(dist.residual_sq, 30 * 0.3**2)
    # ungated, the same net acts from the first step
    ungated = DistilledResidual(env, ctrl, _constant_net(cols, 0.5), 0.6)
    obs, _ = env.reset(seed=seed)
    want = np.clip(ctrl(obs).astype(np.float64) + 0.3, -1, 1).astype(np.float32)
    np.testing.assert_array_equal(ungated(obs), want)


def test_fit_learns_recorded_pairs_deterministically_and_round_trips(arm, tmp_path):
    """On the pairs of a walk with a non-zero sequence and of a surviving walk with a zero
    one, the fitted net's training error is well below predicting 0; the same seed gives
    the same net to the bit; a saved net loads with the same predictions."""
    env, ctrl, cols = arm
    seed, calm = _seed(env, ctrl, True), _seed(env, ctrl, False)
    x1, y1 = record_pairs(snapshot_at_push(env, ctrl, seed), ctrl, _residual(), SEQ, cols)
    x0, y0 = record_pairs(snapshot_at_push(env, ctrl, calm), ctrl, np.zeros(SEQ.shape), SEQ, cols)
    x, y = np.concatenate([x1, x0]), np.concatenate([y1, y0])
    kw = {"hidden": (32,), "iterations": 400, "batch": 64, "lr": 3e-3, "seed": 1}
    losses: list[float] = []
    net = fit_mlp(x, y, np.ones(len(x)), cols, losses=losses, **kw)
    err = float(((net.predict(x) - y) ** 2).mean())
    assert err < 0.3 * float((y**2).mean())
    assert np.mean(losses[-20:]) < 0.5 * np.mean(losses[:20])
    again = fit_mlp(x, y, np.ones(len(x)), cols, **kw)
    for p, q in zip(net.net.parameters(), again.net.parameters(), strict=True):
        assert torch.equal(p, q)
    net.save(tmp_path / "net.pt")
    loaded = FittedNet.load(tmp_path / "net.pt")
    np.testing.assert_array_equal(loaded.predict(x), net.predict(x))
    np.testing.assert_array_equal(loaded.columns, cols)
    with pytest.raises(ValueError, match="weights"):
        fit_mlp(x, y, -np.ones(len(x)), cols, **kw)
    with pytest.raises(ValueError, match="no samples"):
        fit_mlp(x[:0], y[:0], np.ones(0), cols, **kw)
    with pytest.raises(ValueError, match="gate"):
        DistilledResidual(env, ctrl, net, gate="later")
    with pytest.raises(ValueError, match="scale"):
        DistilledResidual(env, ctrl, net, scale=-1.0)


def _collect(out, seeds: int = 3, first: int = 1_000_000) -> list[str]:
    return ["collect", "--preset", "hard", "--first-seed", str(first), "--episodes", str(seeds),
            "--workers", "1", "--segments", "4", "--population", "4", "--elites", "2",
            "--iterations", "1", "--out", str(out)]  # fmt: skip


def test_the_tool_collects_resumes_fits_and_tests(tmp_path, monkeypatch, capsys):
    """End to end on three short walks ((b) falls and is rescued, falls unrescued,
    survives): a collect run cut after its first walk and started again writes the file an
    uncut run writes; fit and test run on it and test pairs every walk with (b)."""
    monkeypatch.setitem(rl_distil.PRESETS, "hard", HARD)  # the fork workers inherit it
    whole = tmp_path / "whole.npz"
    assert rl_distil.main([*_collect(whole), "--doc", str(tmp_path / "whole.json")]) == 0
    data = PairSet.load(whole)
    walks = {w["seed"]: w for w in data.meta["walks"]}
    assert [walks[s]["fell"] for s in (1_000_000, 1_000_001, 1_000_002)] == [True, True, False]
    assert walks[1_000_000]["search"]["rescued"] and not walks[1_000_001]["search"]["rescued"]
    assert walks[1_000_001]["samples"] == 0 and walks[1_000_002]["samples"] == 80
    assert data.rescue.sum() == walks[1_000_000]["samples"] > 0
    assert not data.res[~data.rescue].any()
    summary = json.loads((tmp_path / "whole.json").read_text())["summary"]
    assert summary["falls"] == 2 and summary["rescued"] == 1
    assert summary["search_rollouts"]["total"] == 5 and summary["search_cpu_s"]["total"] > 0

    cut = tmp_path / "cut.npz"
    real = rl_distil.snapshot_at_push

    def dies_on_the_second_walk(env, ctrl, seed):
        if seed == 1_000_001:
            raise RuntimeError("cut")
        return real(env, ctrl, seed)

    monkeypatch.setattr(rl_distil, "snapshot_at_push", dies_on_the_second_walk)
    with pytest.raises(RuntimeError, match="cut"):
        rl_distil.main(_collect(cut))
    monkeypatch.undo()
    monkeypatch.setitem(rl_distil.PRESETS, "hard", HARD)
    capsys.readouterr()
    assert rl_distil.main(_collect(cut)) == 0
    assert "1 of 3 walks already collected" in capsys.readouterr().out
    again = PairSet.load(cut)
    for name in ("obs", "res", "seed", "rescue", "columns"):
        np.testing.assert_array_equal(getattr(again, name), getattr(data, name))
    assert not (tmp_path / "cut.npz.parts").exists()
    with pytest.raises(ValueError, match="share walks"):
        PairSet.concat([data, again])
    later = tmp_path / "later.npz"
    assert rl_distil.main(_collect(later, 1, 1_000_003)) == 0  # a walk (b) survives
    assert data.meta["teacher"] == "first"
    for key in ("teacher", "shrink"):  # as in a set collected before the teacher option
        del data.meta[key]
    both = PairSet.concat([data, PairSet.load(later)])
    assert len(both) == len(data) + 80 and len(both.meta["walks"]) == 4

    net = tmp_path / "net.pt"
    fit_doc = tmp_path / "fit.json"
    args = ["fit", "--data", str(whole), str(later), "--out", str(net), "--hidden", "16",
            "--iterations", "50", "--batch", "32", "--holdout-every", "2",
            "--doc", str(fit_doc)]  # fmt: skip
    assert rl_distil.main(args) == 0
    errors = json.loads(fit_doc.read_text())["errors"]
    assert errors["train_rescue"]["samples"] + errors["held_out_rescue"]["samples"] == len(
        data.obs[data.rescue]
    )
    out = tmp_path / "test.json"
    args = ["test", "--net", str(net), "--preset", "hard", "--episodes", "2", "--workers", "1",
            "--variant", "none=1", "--variant", "push=0,1", "--window-s", "0.5",
            "--out", str(out)]  # fmt: skip
    assert rl_distil.main(args) == 0
    doc = json.loads(out.read_text())
    names = [r["name"] for r in doc["rows"]]
    assert names[0] == "imu-ankle" and len(names) == 4
    assert all(len(r["fell"]) == 2 for r in doc["rows"])
    assert doc["rows"][2]["fell"] == doc["rows"][0]["fell"]  # scale 0: (b)'s walks
    assert doc["rows"][1]["vs_imu_ankle"]["episodes"] == 2 and doc["commit"]
    assert doc["rows"][2]["residual_rms"] == [0.0, 0.0]
    assert all(x > 0 for x in doc["rows"][1]["residual_rms"])


def test_the_smallest_teacher_end_to_end(arm, tmp_path, monkeypatch, capsys):
    """``--teacher smallest`` on a walk (b) falls on and the search rescues, and one it
    survives: the label is the shrunk rescue (no larger than the search's first survivor,
    which is the first teacher's label on the same walk), the recorded pairs are it window
    by window, it saves the walk rolled out from a fresh snapshot; the teacher is recorded,
    and a resume or a data set that would mix teachers is refused."""
    env, ctrl, _ = arm
    monkeypatch.setitem(rl_distil.PRESETS, "hard", HARD)  # the fork workers inherit it
    shrink = ["--teacher", "smallest", "--shrink-population", "4", "--shrink-elites", "2",
              "--shrink-iterations", "1"]  # fmt: skip
    seeds = (1_000_000, 1_000_002)  # rescued, survives
    first_out, small_out = tmp_path / "first.npz", tmp_path / "small.npz"
    assert rl_distil.main(_collect(first_out, 1)) == 0
    assert rl_distil.main(_collect(tmp_path / "calm.npz", 1, seeds[1])) == 0
    args = [*_collect(small_out, 1), *shrink, "--doc", str(tmp_path / "small.json")]
    assert rl_distil.main(args) == 0
    first, small = PairSet.load(first_out), PairSet.load(small_out)
    doc = json.loads((tmp_path / "small.json").read_text())
    assert doc["teacher"] == small.meta["teacher"] == "smallest"
    assert doc["shrink"] == {"population": 4, "elites": 2, "iterations": 1, "std_rel": 0.3}
    (w1,), (w,) = first.meta["walks"], small.meta["walks"]
    assert w["search"] == {**w1["search"], "cpu_s": w["search"]["cpu_s"],
                           "wall_s": w["search"]["wall_s"]}  # fmt: skip
    r_first, label = np.array(w1["search"]["residual"]), np.array(w["shrink"]["residual"])
    assert w["shrink"]["rms"] <= w["search"]["rms"] == pytest.approx(np.sqrt(np.mean(r_first**2)))
    np.testing.assert_array_equal(first.res, r_first[np.arange(len(first.res)) // 20])
    np.testing.assert_array_equal(small.res, label[np.arange(len(small.res)) // 20])
    assert len(small.res) == len(first.res) == 80  # the rescued walk lasts the 4 windows
    assert not rollout(snapshot_at_push(env, ctrl, seeds[0]), ctrl, label, SEQ)[0]
    summary = doc["summary"]
    assert summary["label_rms_first"]["n"] == summary["label_rms_smallest"]["n"] == 1
    assert summary["label_rms_smallest"]["mean"] == w["shrink"]["rms"]
    assert summary["shrink_rollouts"]["total"] == w["shrink"]["rollouts"] > 0
    # a walk (b) survives: the same zero pairs whatever the teacher
    calm = tmp_path / "calm-small.npz"
    assert rl_distil.main([*_collect(calm, 1, seeds[1]), *shrink]) == 0
    np.testing.assert_array_equal(PairSet.load(calm).obs, PairSet.load(tmp_path / "calm.npz").obs)
    assert not PairSet.load(calm).res.any() and "shrink" not in PairSet.load(calm).meta["walks"][0]
    with pytest.raises(ValueError, match="teacher"):
        PairSet.concat([first, PairSet.load(calm)])
    # a resume with the other teacher is refused
    real = rl_distil.snapshot_at_push

    def dies_on_the_second_walk(env, ctrl, seed):
        if seed == 1_000_001:
            raise RuntimeError("cut")
        return real(env, ctrl, seed)

    cut = tmp_path / "cut.npz"
    monkeypatch.setattr(rl_distil, "snapshot_at_push", dies_on_the_second_walk)
    with pytest.raises(RuntimeError, match="cut"):
        rl_distil.main([*_collect(cut, 2), *shrink])
    monkeypatch.undo()
    monkeypatch.setitem(rl_distil.PRESETS, "hard", HARD)
    capsys.readouterr()
    with pytest.raises(SystemExit):
        rl_distil.main(_collect(cut, 2))
    assert "teacher" in capsys.readouterr().err


BAD_SHRINK = ["collect", "--teacher", "smallest", "--shrink-elites", "9",
              "--shrink-population", "4", "--out", "x.npz"]  # fmt: skip


@pytest.mark.parametrize(
    "args, message",
    [
        (["collect", "--first-seed", "2000100", "--episodes", "2", "--out", "x.npz"], "test seeds"),
        (["collect", "--first-seed", "-3", "--out", "x.npz"], "first-seed"),
        (["test", "--net", "missing.pt"], "missing.pt"),
        (["fit", "--data", "missing.npz", "--out", "n.pt"], "missing.npz"),
        (BAD_SHRINK, "shrink-elites"),
    ],
)
def test_bad_input_is_a_usage_error(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        rl_distil.main(args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_a_bad_variant_or_net_file_is_a_usage_error(arm, tmp_path, capsys):
    env, ctrl, cols = arm
    FittedNet.zeros(cols).save(tmp_path / "net.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a net")
    for args, message in (
        (["--variant", "later=1"], "GATE"),
        (["--variant", "push=-1"], "scales >= 0"),
        (["--variant", "push=x"], "numbers"),
    ):
        with pytest.raises(SystemExit):
            rl_distil.main(["test", "--net", str(tmp_path / "net.pt"), *args])
        assert message in capsys.readouterr().err
    with pytest.raises(SystemExit):
        rl_distil.main(["test", "--net", str(tmp_path / "junk.pt")])
    assert "not a distilled net" in capsys.readouterr().err
