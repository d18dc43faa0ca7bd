"""Residual policies on controller (b): the task, the condition-blind start, the resume."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from run_state import same, same_futures

from training.config import TaskConfig
from training.controllers import ImuAnkleStabiliser
from training.envs import make_env
from training.residual import PRIVILEGED, ResidualTask
from training.rl_train import (
    base_params,
    build_model,
    make_training_venv,
    residual_config,
)

ROOT = Path(__file__).resolve().parents[2]
BASE = base_params()
GAINS = {"kp": BASE["kp"], "kd_s": BASE["kd_s"]}


def _task(**kw) -> TaskConfig:
    base = dict(gravity_source="imu", attitude_kp=BASE["attitude_kp"], max_episode_steps=120,
                push_window_s=(0.5, 0.6), push_force_range_n=(300.0, 300.0))  # fmt: skip
    base.update(kw)
    return dataclasses.replace(TaskConfig(), **base)


@pytest.mark.slow
def test_zero_residual_is_controller_b_exactly():
    """The residual env with zero residual walks bit-identically to (b) alone."""
    ref = make_env("none", _task())
    ctrl = ImuAnkleStabiliser(ref, **GAINS)
    res = ResidualTask(make_env("none", _task()), GAINS)
    obs_b, _ = ref.reset(seed=5)
    res.reset(seed=5)
    for _ in range(120):
        obs_b, _, term_b, trunc_b, info_b = ref.step(ctrl(obs_b))
        _, _, term_r, trunc_r, info_r = res.step(np.zeros(4))
        assert np.array_equal(info_b["truth"]["base_pos"], info_r["truth"]["base_pos"])
        assert (term_b, trunc_b) == (term_r, trunc_r)
        if term_b or trunc_b:
            break


def test_with_the_hip_action_a_zero_residual_is_still_b_exactly():
    """Over a `TrunkTiltTask` env (``task.trunk_tilt_scale_rad`` > 0) the residual is 6-dim,
    its observation carries the commanded tilt in the common block, and a zero residual
    walks bit-identically to (b) in the plain task; a nonzero trunk residual tilts the
    simulated trunk."""
    ref = make_env("none", _task())
    ctrl = ImuAnkleStabiliser(ref, **GAINS)
    res = ResidualTask(make_env("none", _task(trunk_tilt_scale_rad=0.15)), GAINS)
    assert res.action_space.shape == (6,)
    assert res.layout.n_common == len(ResidualTask(make_env("none", _task()), GAINS)._common) + 4
    obs_b, _ = ref.reset(seed=5)
    res.reset(seed=5)
    for _ in range(60):
        obs_b, _, term_b, _, info_b = ref.step(ctrl(obs_b))
        _, _, term_r, _, info_r = res.step(np.zeros(6))
        assert np.array_equal(info_b["truth"]["base_pos"], info_r["truth"]["base_pos"])
        assert term_b == term_r
    with pytest.raises(ValueError, match=r"\(6,\)"):
        res.step(np.zeros(4))
    # from here the trunk pitched forward by the residual alone (+0.15 rad), against the
    # same walk with a zero residual: the simulated trunk's pitch differs by > 0.1 rad
    twin = ResidualTask(make_env("none", _task(trunk_tilt_scale_rad=0.15)), GAINS)
    twin.reset(seed=5)
    for _ in range(60):
        twin.step(np.zeros(6))
    for _ in range(20):
        *_, info = res.step(np.array([0, 0, 0, 0, 1.0, 0]))
        *_, info_0 = twin.step(np.zeros(6))

    def pitch(q):
        w, x, y, z = q
        return np.arcsin(2 * (w * y - x * z))

    assert pitch(info["truth"]["base_quat"][-1]) - pitch(info_0["truth"]["base_quat"][-1]) > 0.1
    from training.timing import StepTimingTask

    with pytest.raises(ValueError, match="action shape"):
        ResidualTask(StepTimingTask(make_env("none", _task())), GAINS)


@pytest.mark.slow
def test_privileged_inputs_are_the_simulators_truth():
    """CoM error against the plan, the push as scheduled, payload and friction."""
    env = ResidualTask(make_env("none", _task()), GAINS)
    obs, info = env.reset(seed=2)
    inner = env.unwrapped
    (start, force, duration), = info["pushes"]  # fmt: skip
    priv = slice(env.layout.n_actor, None)
    p = dict(zip(PRIVILEGED, obs[priv], strict=True))
    assert p["payload_kg"] == pytest.approx(inner.payload_kg, abs=1e-5)
    assert 0.7 <= p["friction"] <= 1.0
    seen_push = []
    for _ in range(80):
        obs, _, term, trunc, info = env.step(np.zeros(4))
        p = dict(zip(PRIVILEGED, obs[priv].astype(float), strict=True))
        k = inner.plan.index(inner.time_s)
        err = info["truth"]["com_pos"][-1, :2] - inner.plan.com[k, :2]
        assert [p["com_err_x"], p["com_err_y"]] == pytest.approx(err, abs=1e-6)
        seen_push.append(np.hypot(p["push_x_kn"], p["push_y_kn"]) * 1000)
        if term or trunc:
            break
    t = np.arange(1, len(seen_push) + 1) * inner.dt
    on = (t - inner.dt >= start - 1e-9) & (t <= start + duration + 1e-9)
    assert max(seen_push) == pytest.approx(np.hypot(*force[:2]), rel=1e-6)
    assert np.allclose(np.array(seen_push)[~on], 0.0)


def _models(seed=3):
    cfg = residual_config("small", attitude_kp=BASE["attitude_kp"])
    return {fb: build_model(cfg, make_training_venv(fb, cfg, BASE), seed)
            for fb in ("none", "sensed", "estimated")}  # fmt: skip


@pytest.mark.slow
def test_every_condition_starts_from_the_identical_policy():
    """Same weights outside the force inputs, force weights zero, the same action
    distribution and value whatever the forces say, and a zero mean residual."""
    models = _models()
    ref = models["none"].policy
    rng = np.random.default_rng(0)
    lay = models["none"].get_env().get_attr("layout")[0]
    x = rng.normal(size=(16, lay.n_common + lay.n_privileged)).astype(np.float32)
    with torch.no_grad():
        out_ref = ref.get_distribution(torch.as_tensor(x))
        v_ref = ref.predict_values(torch.as_tensor(x))
    for fb, m in models.items():
        sd = m.policy.state_dict()
        for k, v in ref.state_dict().items():
            assert torch.equal(sd[k], v), f"{fb}: {k} differs from the none condition's"
        if fb != "none":
            assert torch.count_nonzero(sd["mlp_extractor.actor_force.weight"]) == 0
        n_f = m.get_env().get_attr("layout")[0].n_force
        forces = rng.normal(scale=5.0, size=(16, n_f)).astype(np.float32)
        xf = np.concatenate([x[:, : lay.n_common], forces, x[:, lay.n_common :]], axis=1)
        with torch.no_grad():
            dist = m.policy.get_distribution(torch.as_tensor(xf))
            v = m.policy.predict_values(torch.as_tensor(xf))
        assert torch.equal(dist.distribution.mean, out_ref.distribution.mean)
        assert torch.equal(dist.distribution.stddev, out_ref.distribution.stddev)
        assert torch.equal(v, v_ref)
    assert torch.count_nonzero(out_ref.distribution.mean) == 0
    assert torch.allclose(out_ref.distribution.stddev, torch.tensor(np.exp(-2.5)).float())


@pytest.mark.slow
def test_actor_and_critic_read_only_their_blocks():
    """The actor ignores the privileged block, the critic the force block."""
    m = _models()["sensed"]
    pol = m.policy
    with torch.no_grad():  # give the zero-initialised layers weights, so reading would show
        pol.action_net.weight.normal_()
        pol.mlp_extractor.actor_force.weight.normal_()
    lay = m.get_env().get_attr("layout")[0]
    x = torch.randn(8, lay.n_total)
    y = x.clone()
    y[:, lay.n_actor :] += 3.0  # privileged
    z = x.clone()
    z[:, lay.n_common : lay.n_actor] += 3.0  # forces
    with torch.no_grad():
        mean = lambda t: pol.get_distribution(t).distribution.mean  # noqa: E731
        assert torch.equal(mean(x), mean(y)) and not torch.equal(mean(x), mean(z))
        assert torch.equal(pol.predict_values(x), pol.predict_values(z))
        assert not torch.equal(pol.predict_values(x), pol.predict_values(y))


def _run(tmp: Path, *extra: str) -> None:
    cmd = [sys.executable, "-m", "training.tools.rl_run", "--feedback", "none", "--seed", "1",
           "--preset", "small", *extra]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)


def _state(run: Path) -> dict:
    return torch.load(run / "checkpoint.pt", weights_only=False)


@pytest.mark.slow
def test_a_stopped_run_resumes_bit_identically(tmp_path, monkeypatch):
    """Stopped after its first checkpoint and continued in a new process, a run ends
    with the same weights, optimizer, normalisation, envs, RNGs and episode log as a
    run never stopped; continued without its RNG states it would not."""
    whole, split = tmp_path / "whole", tmp_path / "split"
    _run(tmp_path, "--run-dir", str(whole))
    _run(tmp_path, "--run-dir", str(split), "--stop-after", "256")
    assert not (split / "done.json").exists()
    assert _state(split)["num_timesteps"] == 256
    _run(tmp_path, "--run-dir", str(split))
    a, b = _state(whole), _state(split)
    for key in ("policy", "optimizer", "norm_state", "norm_returns", "last_obs", "rng", "log",
                "num_timesteps", "n_updates", "episode_num"):  # fmt: skip
        assert same(a[key], b[key]), f"{key} differs after the resume"
    same_futures(a["venv"], b["venv"])
    assert json.loads((whole / "done.json").read_text())["steps"] == 512
    assert a["log"]["episodes"], "the small run should finish training episodes"

    # the negative control: the same resume without restoring the RNG states
    import training.rl_checkpoint as rl_checkpoint
    import training.rl_train as rl

    again = tmp_path / "again"
    _run(tmp_path, "--run-dir", str(again), "--stop-after", "256")
    monkeypatch.setattr(rl_checkpoint, "_set_rng_state", lambda state: None)
    torch.manual_seed(12345)
    cfg = residual_config("small", attitude_kp=BASE["attitude_kp"])
    from training.experiment import git_commit

    rl.run("none", 1, again, cfg, BASE, commit=git_commit())
    c = _state(again)
    assert not same(a["policy"], c["policy"])


@pytest.mark.slow
def test_a_run_folder_of_another_config_is_refused(tmp_path):
    run = tmp_path / "r"
    _run(tmp_path, "--run-dir", str(run), "--stop-after", "256")
    cfg = residual_config("small", ["hyperparams.gamma=0.99"], attitude_kp=BASE["attitude_kp"])
    from training.rl_train import run as train_run

    with pytest.raises(ValueError, match="another config"):
        train_run("none", 1, run, cfg, BASE)


@pytest.mark.slow
def test_actor_warmup_freezes_the_actor_then_releases_it(tmp_path):
    """With ``actor_warmup_steps`` the updates of the first chunk leave every actor
    parameter (layers, action head, log std) at its initial value while the critic
    learns; the next chunk's updates move the actor."""
    run = tmp_path / "w"
    _run(tmp_path, "--run-dir", str(run), "--stop-after", "256",
         "hyperparams.actor_warmup_steps=256", "hyperparams.target_kl=0.05")  # fmt: skip
    cfg = residual_config("small", attitude_kp=BASE["attitude_kp"])
    init = build_model(cfg, make_training_venv("none", cfg, BASE), 1).policy.state_dict()
    after = _state(run)["policy"]
    assert _state(run)["n_updates"] > 0
    actor = ("mlp_extractor.actor_in.", "mlp_extractor.actor_rest.", "action_net.", "log_std")
    for key, value in init.items():
        moved = not torch.equal(value, after[key])
        assert moved != key.startswith(actor), f"{key} {'moved' if moved else 'stayed'}"
    _run(tmp_path, "--run-dir", str(run), "hyperparams.actor_warmup_steps=256",
         "hyperparams.target_kl=0.05")  # fmt: skip
    done = _state(run)["policy"]
    assert not torch.equal(done["action_net.weight"], init["action_net.weight"])
    assert not torch.equal(done["log_std"], init["log_std"])


def test_survival_preset_rewards_survival_alone():
    """The ``survival`` preset's task pays alive + fall + the residual penalty only:
    the CoM and upright terms are zero and the residual penalty has weight 1."""
    cfg = residual_config("survival", ["task.max_episode_steps=5"], BASE["attitude_kp"])
    venv = make_training_venv("none", cfg, BASE)
    assert venv.get_attr("action_weight") == [1.0, 1.0]
    venv.reset()
    r = np.full((2, 4), 0.5, dtype=np.float32)
    _, _, _, infos = venv.step(r)
    for info in infos:
        assert info["reward_com"] == 0.0 and info["reward_upright"] == 0.0
        assert info["reward_action"] == pytest.approx(-0.25)
    venv.close()


def test_warmup_is_refused_by_the_plain_trainer():
    from training.config import ConfigError, load_config
    from training.train import build_model as plain_build

    cfg = load_config("ppo", ["hyperparams.actor_warmup_steps=10"])
    with pytest.raises(ConfigError, match="residual-trainer option"):
        plain_build(cfg, None, 0, None)


def test_checkpoint_interval_is_checked():
    with pytest.raises(ValueError, match="multiple of"):
        residual_config("small", ["eval.freq=200"])
    with pytest.raises(ValueError, match="<= 100000"):
        residual_config("pilot", ["eval.freq=102400"])


@pytest.mark.slow
def _flip_first_outcome(chunk) -> None:
    """Make a test chunk file say its first walk ended the other way."""
    doc = json.loads(chunk.read_text())
    doc["rows"][0]["fell"] = not doc["rows"][0]["fell"]
    chunk.write_text(json.dumps(doc))


def test_the_grid_tests_pairs_and_reports_and_resumes(tmp_path):
    """The small grid end to end: the RL arm in summary.json (kind rl, seeds), its
    figures recomputed here from the episode files, and a second run that redoes nothing."""
    from training.stats import gate_pass_probability, paired, wilson

    out = tmp_path / "grid"
    cmd = [sys.executable, "-m", "training.tools.rl_grid", "--out", str(out), "--seeds", "0",
           "--preset", "small", "--test-episodes", "2", "--workers", "2"]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    summary = json.loads((out / "summary.json").read_text())
    arm = summary["arms"]["rl-none-small"]
    assert arm["kind"] == "rl" and arm["seeds"] == [0] and arm["episodes"] == 2
    rows = json.loads((out / "episodes/none-s0/test-2000000.json").read_text())["rows"]
    b = json.loads((out / "episodes/imu-ankle/test-2000000.json").read_text())["rows"]
    assert [r["seed"] for r in rows] == [r["seed"] for r in b] == [2000000, 2000001]
    fell = [r["fell"] for r in rows]
    (seed,) = arm["per_seed"]
    assert seed["fall_rate"] == np.mean(fell)
    assert seed["ci95"] == list(wilson(sum(fell), 2))
    assert seed["vs_imu_ankle"] == paired(fell, [r["fell"] for r in b])
    # the gate's difficulty at this arm's gain: 3 seeds on the gate's 200 walks
    v, chance = seed["vs_imu_ankle"], arm["gate_pass_probability"]
    discordance = (v["a_only"] + v["b_only"]) / 2
    assert (chance["seeds"], chance["episodes"], chance["test_episodes"]) == (3, 200, 2)
    assert chance["discordance"] == discordance
    for key, n in (("p", 200), ("p_at_test_episodes", 2)):
        want = gate_pass_probability(-v["diff_points"], discordance, n, 3) if discordance else 0.0
        assert chance[key] == pytest.approx(want)
    assert (out / "training_curves.png").stat().st_size > 0
    assert summary["commit"] in (out / "command.txt").read_text()
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.json") if p.name != "summary.json"}
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert json.loads((out / "summary.json").read_text())["arms"] == summary["arms"]

    # archived without model or checkpoint, the report rebuilds the same arms from it
    import shutil

    from training.rl_report import write_report
    from training.tools.rl_archive import archive

    arch = tmp_path / "archive"
    assert archive(out, arch) == {"none-s0": 2}
    assert not list(arch.rglob("*.pt")) and not list(arch.rglob("*.zip"))
    rebuilt = write_report(arch, ["none-s0"], 2, "small")["arms"]
    assert json.loads(json.dumps(rebuilt)) == summary["arms"]  # via JSON: NaN is one object
    assert archive(out, arch) == {}  # already there: nothing copied, no command repeated
    assert (arch / "command.txt").read_text() == (out / "command.txt").read_text()
    # a second grid (here: the same files under another run name, run later) merges in
    other = tmp_path / "other"
    shutil.copytree(out, other, ignore=shutil.ignore_patterns("*.pt", "*.zip", "*.pkl"))
    (other / "runs/none-s0").rename(other / "runs/none-s9")
    (other / "episodes/none-s0").rename(other / "episodes/none-s9")
    with (other / "command.txt").open("a") as f:
        f.write("2099-01-01 00:00:00 UTC: python -m training.tools.rl_grid ...\ncommit abc\n")
    assert archive(other, arch) == {"none-s9": 2}
    assert (arch / "command.txt").read_text().count("rl_grid") == 3  # 2 here, 1 new
    # a grid whose (b) fell elsewhere is another experiment: refused before any copy
    (other / "runs/none-s9").rename(other / "runs/none-s8")
    (other / "episodes/none-s9").rename(other / "episodes/none-s8")
    _flip_first_outcome(other / "episodes/imu-ankle/test-2000000.json")
    with pytest.raises(ValueError, match="not one experiment"):
        archive(other, arch)
    assert not (arch / "runs/none-s8").exists()
    _flip_first_outcome(arch / "episodes/none-s0/test-2000000.json")
    with pytest.raises(ValueError, match="another run"):
        archive(out, arch)

    # merged into (a copy of) part 1's summary under a design's name, rendered with it
    docs = tmp_path / "feedback"
    shutil.copytree(ROOT / "docs/results/feedback", docs, ignore=shutil.ignore_patterns("media"))
    before = json.loads((docs / "summary.json").read_text())["arms"]
    part1 = {k: v for k, v in before.items() if k != "rl-none-survival"}  # kept as they were
    cmd = [sys.executable, "-m", "training.tools.rl_report", str(out), "--runs", "none-s0",
           "--test-episodes", "2", "--design", "survival", "--merge-into",
           str(docs / "summary.json")]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    merged = json.loads((docs / "summary.json").read_text())
    assert {k: v for k, v in merged["arms"].items() if k in part1} == part1
    rl = merged["arms"]["rl-none-survival"]
    assert rl["per_seed"] == arm["per_seed"] and rl["design"] == "survival"
    assert merged["rl_gates"]["survival"]["seeds"] == 1
    md = (docs / "results.md").read_text()
    assert "| rl-none-survival | none |" in md and "Gate of design `survival`" in md
    for name in part1:
        assert f"| {name} |" in md


@pytest.mark.slow
def test_the_test_controller_acts_as_the_trained_policy_did():
    """`PolicyController` on a task observation gives the action the policy gave in
    its training env (normalised observation, privileged block unread)."""
    from training.rl_train import policy_controller

    cfg = residual_config("small", attitude_kp=BASE["attitude_kp"])
    venv = make_training_venv("sensed", cfg, BASE)
    model = build_model(cfg, venv, 0)
    with torch.no_grad():  # a policy that does something
        model.policy.action_net.weight.normal_(std=0.5)
        model.policy.mlp_extractor.actor_force.weight.normal_(std=0.1)
    obs = venv.reset()
    for _ in range(20):
        obs, *_ = venv.step(model.predict(obs, deterministic=True)[0])
    venv.training = False
    residual_env = venv.venv.envs[0]
    while not isinstance(residual_env, ResidualTask):
        residual_env = residual_env.env
    task_obs = residual_env._task_obs
    act, _ = model.predict(obs[:1], deterministic=True)  # env 0 alone: a batch of one
    ctrl = policy_controller(model, residual_env.env, BASE)
    assert np.array_equal(ctrl(task_obs), residual_env.total_action(task_obs, act[0]))
    assert np.any(act[0] != 0)
    # in the batch of both training envs only float rounding differs
    batch, _ = model.predict(obs, deterministic=True)
    assert np.allclose(batch[0], act[0], atol=1e-5)


def test_reward_weights_keep_part_1s_episodes_for_b(tmp_path):
    """A design that changes only the reward's weights, or adds the hip action (b) leaves
    upright, meets part 1's episodes, so (b)'s committed outcomes pair with it; a changed
    push range does not."""
    from training.config import save_config
    from training.rl_report import _b_falls

    doc = json.loads((ROOT / "docs/results/feedback/test_episodes.json").read_text())
    fell = doc["arms"]["imu-ankle"]["fell"][:3]
    rows = [{"seed": s, "fell": bool(f)} for s, f in zip(doc["seeds"][:3], fell, strict=True)]
    (tmp_path / "episodes/imu-ankle").mkdir(parents=True)
    (tmp_path / "episodes/imu-ankle/test-2000000.json").write_text(json.dumps({"rows": rows}))
    designs = (("survival", "survival", []), ("sac-fixed-hip", "sac-fixed-hip", []),
               ("pushes", "pilot", ["task.push_force_range_n=[100,200]"]))  # fmt: skip
    for name, preset, over in designs:
        cfg = residual_config(preset, over, BASE["attitude_kp"])
        (tmp_path / "runs" / name).mkdir(parents=True)
        save_config(cfg, tmp_path / "runs" / name / "config.yml", base_params=BASE, seed=0)
        b, source = _b_falls(tmp_path, [name], 3)
        if name != "pushes":
            assert "part 1" in source["source"] and source["rerun_check"].startswith("3/3")
            assert len(b) == len(doc["seeds"])
        else:
            assert "re-run on 3" in source["source"] and len(b) == 3


def test_the_grid_will_not_extend_a_run_under_its_old_test_chunks(tmp_path, capsys):
    """A finished run asked for more steps is extended only where no test episode of its
    shorter self can be mistaken for the longer policy's."""
    from training.tools import rl_grid

    run = tmp_path / "runs" / "none-s0"
    run.mkdir(parents=True)
    (run / "done.json").write_text(json.dumps({"steps": 512}))
    (tmp_path / "episodes" / "none-s0").mkdir(parents=True)
    argv = ["--out", str(tmp_path), "--seeds", "0", "--preset", "sac-small", "--steps", "768"]
    with pytest.raises(SystemExit) as stop:
        rl_grid.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "finished at 512 steps" in err and "new --out" in err
    assert not (tmp_path / "command.txt").exists()  # refused before anything ran


def test_a_kept_test_chunk_must_be_the_current_policys(tmp_path, capsys):
    """A run extended after its test (e.g. by `rl_run --steps` in the grid's folder) must
    not have its shorter self's walks reported as the longer policy's."""
    from training.tools.rl_grid import _check_chunk

    run, chunk = tmp_path / "runs" / "none-s0", tmp_path / "test-2000000.json"
    run.mkdir(parents=True)
    (run / "done.json").write_text(json.dumps({"steps": 512}))
    chunk.write_text(json.dumps({"rows": []}))  # written before chunks named their policy
    assert _check_chunk(chunk, run) == 0
    chunk.write_text(json.dumps({"rows": [], "policy_steps": 512}))
    assert _check_chunk(chunk, run) == 0
    (run / "done.json").rename(run / "done-512.json")  # extended to 768
    (run / "done.json").write_text(json.dumps({"steps": 768}))
    assert _check_chunk(chunk, run) == 1
    assert "policy of 512 steps, the run now has 768" in capsys.readouterr().out
    chunk.write_text(json.dumps({"rows": []}))
    assert _check_chunk(chunk, run) == 1
    chunk.write_text(json.dumps({"rows": [], "policy_steps": 768}))
    assert _check_chunk(chunk, run) == 0
