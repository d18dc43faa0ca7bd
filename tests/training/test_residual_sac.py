"""The SAC residual design: condition-blind start, block reads, exploration, warm-up, resume."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from run_state import same, same_futures

from training.rl_train import base_params, build_model, make_training_venv, residual_config

ROOT = Path(__file__).resolve().parents[2]
BASE = base_params()


def _cfg(*over: str):
    return residual_config("sac-small", list(over), attitude_kp=BASE["attitude_kp"])


def _models(*over: str) -> dict:
    cfg = _cfg(*over)
    return {fb: build_model(cfg, make_training_venv(fb, cfg, BASE), 3)
            for fb in ("none", "sensed", "estimated")}  # fmt: skip


def _obs(lay, rng, n=16, forces=None) -> torch.Tensor:
    common = rng.normal(size=(n, lay.n_common))
    priv = rng.normal(size=(n, lay.n_privileged))
    f = np.zeros((n, lay.n_force)) if forces is None else forces
    return torch.as_tensor(np.concatenate([common, f, priv], axis=1), dtype=torch.float32)


def _q(policy, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return torch.cat(policy.critic(obs, act), dim=1)


@pytest.mark.slow
def test_every_condition_starts_from_the_identical_sac_policy():
    """Same weights outside the force columns (zero), the same action distribution and
    Q values whatever the forces read, a zero mean residual and std exp(-2.5)."""
    models = _models()
    ref = models["none"].policy
    lay0 = models["none"].get_env().get_attr("layout")[0]
    x = _obs(lay0, np.random.default_rng(0))
    act = torch.as_tensor(np.random.default_rng(1).uniform(-1, 1, (16, 4)), dtype=torch.float32)
    with torch.no_grad():
        mean_ref, log_std_ref, _ = ref.actor.get_action_dist_params(x)
    q_ref = _q(ref, x, act)
    for fb, m in models.items():
        lay = m.get_env().get_attr("layout")[0]
        sd, first = m.policy.state_dict(), m.policy.actor.latent_pi[0].weight
        assert torch.equal(first[:, : lay.n_common], ref.actor.latent_pi[0].weight)
        assert torch.count_nonzero(first[:, lay.n_common :]) == 0
        for k, v in ref.state_dict().items():
            if k != "actor.latent_pi.0.weight":
                assert torch.equal(sd[k], v), f"{fb}: {k} differs from the none condition's"
        forces = np.random.default_rng(2).normal(scale=5.0, size=(16, lay.n_force))
        xf = torch.cat([x[:, : lay0.n_common], torch.as_tensor(forces, dtype=torch.float32),
                        x[:, lay0.n_common :]], dim=1)  # fmt: skip
        with torch.no_grad():
            mean, log_std, _ = m.policy.actor.get_action_dist_params(xf)
        assert torch.equal(mean, mean_ref) and torch.equal(log_std, log_std_ref)
        assert torch.equal(_q(m.policy, xf, act), q_ref)
        assert torch.equal(m.policy.critic_target.state_dict()["qf0.0.weight"],
                           sd["critic.qf0.0.weight"])  # fmt: skip
    assert torch.count_nonzero(mean_ref) == 0
    assert torch.allclose(log_std_ref, torch.full_like(log_std_ref, -2.5))
    with torch.no_grad():  # deterministic action tanh(0): controller (b) exactly
        assert torch.count_nonzero(ref._predict(x, deterministic=True)) == 0


@pytest.mark.slow
def test_sac_actor_and_critic_read_only_their_blocks():
    """The actor ignores the privileged block, the critics the force block."""
    m = _models()["sensed"]
    pol = m.policy
    with torch.no_grad():  # give the zero-initialised weights values, so reading would show
        pol.actor.mu.weight.normal_()
        pol.actor.latent_pi[0].weight.normal_()
    lay = m.get_env().get_attr("layout")[0]
    x = torch.randn(8, lay.n_total)
    act = torch.rand(8, 4) * 2 - 1
    y, z = x.clone(), x.clone()
    y[:, lay.n_actor :] += 3.0  # privileged
    z[:, lay.n_common : lay.n_actor] += 3.0  # forces
    with torch.no_grad():
        mean = lambda t: pol.actor.get_action_dist_params(t)[0]  # noqa: E731
        assert torch.equal(mean(x), mean(y)) and not torch.equal(mean(x), mean(z))
    assert torch.equal(_q(pol, x, act), _q(pol, z, act))
    assert not torch.equal(_q(pol, x, act), _q(pol, y, act))


@pytest.mark.slow
def test_sac_explores_with_its_policy_before_learning_starts():
    """SB3 draws uniform actions before ``learning_starts``; the residual design samples
    its policy (std 0.082 per unit) from step 0, as the exploration check measured."""
    m = _models("hyperparams.learning_starts=400")["none"]
    m.learn(200)
    acts = m.replay_buffer.actions[: m.replay_buffer.pos].reshape(-1, 4)
    assert len(acts) == 200
    # uniform on [-1, 1] would give std 0.58 and |a| > 0.5 half the time
    assert 0.05 < acts.std() < 0.12 and np.abs(acts).max() < 0.5


def _run(*extra: str) -> None:
    cmd = [sys.executable, "-m", "training.tools.rl_run", "--feedback", "none", "--seed", "1",
           "--preset", "sac-small", *extra]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)


def _state(run: Path) -> dict:
    return torch.load(run / "checkpoint.pt", weights_only=False)


FIXED = ("hyperparams.fixed_exploration=true", 'hyperparams.ent_coef="0.0"',
         "hyperparams.residual_anchor=5.0")  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("extra", [(), FIXED], ids=["auto-entropy", "fixed-anchored"])
def test_a_stopped_sac_run_resumes_bit_identically(tmp_path, extra):
    """Stopped after its first checkpoint and continued in a new process, a SAC run ends
    with the same weights, optimizers, entropy coefficient, replay buffer,
    normalisation, envs, RNGs and episode log as a run never stopped (SB3's update
    with a tuned temperature, and the anchored update with fixed exploration)."""
    whole, split = tmp_path / "whole", tmp_path / "split"
    _run("--run-dir", str(whole), *extra)
    _run("--run-dir", str(split), "--stop-after", "256", *extra)
    assert _state(split)["num_timesteps"] == 256 and not (split / "done.json").exists()
    _run("--run-dir", str(split), *extra)
    a, b = _state(whole), _state(split)
    assert a["algo"] == "sac" and a["n_updates"] > 0
    assert ("log_ent_coef" in a) == (not extra)
    for key in ("policy", "optimizer", "log_ent_coef", "norm_state", "last_obs", "rng", "log",
                "num_timesteps", "n_updates", "episode_num"):  # fmt: skip
        if key in a or key in b:
            assert same(a[key], b[key]), f"{key} differs after the resume"
    import pickle

    ra, rb = pickle.loads(a["replay_buffer"]), pickle.loads(b["replay_buffer"])
    assert ra.pos == rb.pos and ra.full == rb.full
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        assert np.array_equal(getattr(ra, name), getattr(rb, name)), name
    same_futures(a["venv"], b["venv"])
    assert json.loads((whole / "done.json").read_text())["steps"] == 512


@pytest.mark.slow
def test_a_finished_sac_run_extended_to_more_steps_ends_as_a_longer_run(tmp_path):
    """A run finished at 384 steps (mid-chunk: the chunks are 256) and then asked for
    768 continues from its end and ends with the weights, optimizers, replay buffer,
    normalisation, envs and RNGs of a run of 768 steps from the start; its shorter end
    is kept and the config says what it was extended from."""
    longer, extended = tmp_path / "longer", tmp_path / "extended"
    _run("--run-dir", str(longer), "--steps", "768", *FIXED)
    _run("--run-dir", str(extended), "--steps", "384", *FIXED)
    short = json.loads((extended / "done.json").read_text())
    assert short["steps"] == 384
    # an extension killed half-way (its end moved aside, the config not yet rewritten)
    (extended / "done.json").rename(extended / "done-384.json")
    (extended / "model.zip").rename(extended / "model-384.zip")
    _run("--run-dir", str(extended), "--steps", "768", *FIXED)
    a, b = _state(longer), _state(extended)
    assert a["num_timesteps"] == b["num_timesteps"] == 768 and a["n_updates"] > 0
    for key in ("policy", "optimizer", "norm_state", "last_obs", "rng", "n_updates",
                "episode_num"):  # fmt: skip
        assert same(a[key], b[key]), f"{key} differs after the extension"
    assert same(a["log"]["episodes"], b["log"]["episodes"])
    # the extended run was also monitored at its first end, 384 steps
    steps = [m["steps"] for m in b["log"]["monitor"]]
    assert steps == [256, 384, 640, 768] and [m["steps"] for m in a["log"]["monitor"]] == [
        256,
        512,
        768,
    ]
    assert a["log"]["monitor"][-1] == b["log"]["monitor"][-1]
    import pickle

    ra, rb = pickle.loads(a["replay_buffer"]), pickle.loads(b["replay_buffer"])
    for name in ("observations", "actions", "rewards", "dones"):
        assert np.array_equal(getattr(ra, name), getattr(rb, name)), name
    same_futures(a["venv"], b["venv"])
    assert json.loads((extended / "done-384.json").read_text()) == short
    for name in ("model-384.zip", "vecnormalize-384.pkl", "model.zip", "vecnormalize.pkl"):
        assert (extended / name).exists(), name
    from training.config import load_saved_config

    cfg, extra = load_saved_config(extended / "config.yml")
    assert cfg.n_timesteps == 768 and [e["steps"] for e in extra["extended_from"]] == [384]
    # another config is still refused, a shorter ask returns the finished run
    with pytest.raises(subprocess.CalledProcessError) as err:
        _run("--run-dir", str(extended), "--steps", "1024", "hyperparams.residual_anchor=1.0")
    assert "another config" in err.value.stderr
    _run("--run-dir", str(extended), "--steps", "512", *FIXED)
    assert json.loads((extended / "done.json").read_text())["steps"] == 768


@pytest.mark.slow
def test_sac_actor_warmup_freezes_the_actor_and_entropy_then_releases(tmp_path):
    """With ``actor_warmup_steps`` every update of the first chunk leaves the actor and
    the entropy coefficient at their initial values while the critics learn; the next
    chunk's updates move both, the actor at its own learning rate."""
    run = tmp_path / "w"
    warm = ("hyperparams.actor_warmup_steps=256", "hyperparams.actor_learning_rate=1e-4")
    _run("--run-dir", str(run), "--stop-after", "256", *warm)
    init = build_model(_cfg(*warm), make_training_venv("none", _cfg(*warm), BASE), 1)
    s = _state(run)
    assert s["n_updates"] > 0
    lr = {k: opt["param_groups"][0]["lr"] for k, opt in s["optimizer"].items()}
    assert lr == {"actor": 0.0, "critic": 3e-4, "ent_coef": 0.0}
    for key, value in init.policy.state_dict().items():
        moved = not torch.equal(value, s["policy"][key])
        assert moved == key.startswith(("critic.", "critic_target.")), (
            f"{key} {'moved' if moved else 'stayed'}"
        )
    assert torch.equal(s["log_ent_coef"], init.log_ent_coef.detach())
    _run("--run-dir", str(run), *warm)
    done = _state(run)
    lr = {k: opt["param_groups"][0]["lr"] for k, opt in done["optimizer"].items()}
    assert lr == {"actor": 1e-4, "critic": 3e-4, "ent_coef": 3e-4}
    assert not torch.equal(done["policy"]["actor.mu.weight"], init.actor.mu.weight)
    assert not torch.equal(done["log_ent_coef"], init.log_ent_coef.detach())


def test_a_sac_checkpoint_interval_is_checked():
    with pytest.raises(ValueError, match="multiple of n_envs"):
        _cfg("eval.freq=255")


@pytest.mark.slow
def test_the_grid_tests_a_sac_design_and_films_it(tmp_path):
    """The grid trains, loads (`training.rl_checkpoint.load_model`) and tests a SAC run, and
    names and records its design; the loaded policy is the trained one. `write_rl_media`
    films (b) and the run side by side, each tile's fall that of the test episode."""
    out = tmp_path / "grid"
    cmd = [sys.executable, "-m", "training.tools.rl_grid", "--out", str(out), "--seeds", "0",
           "--preset", "sac-small", "--test-episodes", "2", "--workers", "2"]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    arm = json.loads((out / "summary.json").read_text())["arms"]["rl-none-sac-small"]
    assert arm["design_config"]["algo"] == "sac" and arm["episodes"] == 2
    assert arm["design_config"]["hyperparams.target_entropy"] == -4.32

    from training.rl_checkpoint import load_model

    run = out / "runs/none-s0"
    model = load_model(run / "model.zip", "sac")
    trained = torch.load(run / "checkpoint.pt", weights_only=False)["policy"]
    for key, value in model.policy.state_dict().items():
        assert torch.equal(value, trained[key]), key

    from training.tools.rl_buffer import buffer_table

    rows = buffer_table(run, 128)  # what it explored: every transition, in step order
    assert sum(r["transitions"] for r in rows) == 512 and rows[0]["steps"] == [0, 128]
    assert max(rows[0]["std"]) < 0.15 and rows[0]["near_bounds"] == 0.0  # std 0.082 at first

    from PIL import Image

    from training.rl_media import first_b_fall, write_rl_media
    from training.rl_report import PART1_EPISODES

    doc = json.loads(PART1_EPISODES.read_text())
    first = doc["seeds"].index(first_b_fall())
    b_fell = doc["arms"]["imu-ankle"]["fell"]
    assert b_fell[first] and not any(b_fell[:first])
    test = json.loads((out / "episodes/none-s0/test-2000000.json").read_text())["rows"]
    recs = write_rl_media(out, ["none-s0"], "sac-small", tmp_path / "report", seed=2000000)
    assert [r["arm"] for r in recs] == ["imu-ankle", "rl-none-sac-small"]
    assert recs[1]["fell"] == test[0]["fell"]
    gif = Image.open(tmp_path / "report" / recs[0]["file"])
    assert gif.size == (2 * 160, 120) and gif.n_frames >= 2

    from training.tools.rl_residual import residual_stats

    stats = residual_stats(run, 2)  # the same policy on the same two test walks
    assert stats["falls"] == sum(r["fell"] for r in test)
    assert stats["steps"] == sum(r["steps"] for r in test)
    assert all(0.0 <= v <= 1.0 for v in stats["max_abs"]) and np.all(np.isfinite(stats["rms"]))


def _filled(*over: str):
    """A sac-small model whose buffer holds 200 transitions and which has not trained."""
    m = _models("hyperparams.learning_starts=10000", *over)["none"]
    m.learn(200)
    return m


def _snapshot(m) -> dict:
    import copy
    import random

    return copy.deepcopy({
        "policy": m.policy.state_dict(), "alpha": m.log_ent_coef.detach().clone(),
        "opts": [o.state_dict() for o in (m.actor.optimizer, m.critic.optimizer,
                                           m.ent_coef_optimizer)],
        "rng": (torch.get_rng_state(), np.random.get_state(), random.getstate()),  # noqa: NPY002
    })  # fmt: skip


def _restore(m, snap: dict) -> None:
    import random

    m.policy.load_state_dict(snap["policy"])
    with torch.no_grad():
        m.log_ent_coef.copy_(snap["alpha"])
    for o, sd in zip((m.actor.optimizer, m.critic.optimizer, m.ent_coef_optimizer),
                     snap["opts"], strict=True):  # fmt: skip
        o.load_state_dict(sd)
    torch.set_rng_state(snap["rng"][0])
    np.random.set_state(snap["rng"][1])  # noqa: NPY002
    random.setstate(snap["rng"][2])


@pytest.mark.slow
def test_the_anchored_update_is_sacs_update_plus_the_anchor():
    """With a zero anchor the anchored update is SB3's SAC update bit for bit (same
    state, same random streams); with an anchor the actor's residuals end smaller."""
    from training.asymmetric_sac import anchored_update

    m = _filled()
    with torch.no_grad():  # start the actor off (b): a residual of tanh(0.5) = 0.46
        m.actor.mu.bias.fill_(0.5)
    snap = _snapshot(m)
    m.residual_anchor = 0.0
    m.train(20, 32)  # SB3's own
    sb3 = {k: v.clone() for k, v in m.policy.state_dict().items()}
    _restore(m, snap)
    anchored_update(m, 20, 32)
    for k, v in m.policy.state_dict().items():
        assert torch.equal(v, sb3[k]), f"{k} differs from SB3's update"

    obs = torch.as_tensor(m._vec_normalize_env.normalize_obs(
        m.replay_buffer.observations[: m.replay_buffer.pos].reshape(200, -1)))  # fmt: skip

    def mean_residual() -> float:
        with torch.no_grad():
            return m.actor(obs, deterministic=True).abs().mean().item()

    m.actor_learning_rate = 3e-3  # steps large enough to show in 20 updates
    _restore(m, snap)
    m.train(20, 32)
    free = mean_residual()
    _restore(m, snap)
    m.residual_anchor = 50.0
    m.train(20, 32)
    anchored = mean_residual()
    assert anchored < free - 0.1, (anchored, free)


@pytest.mark.slow
def test_fixed_exploration_keeps_the_std_and_moves_the_mean():
    """``fixed_exploration``: updates leave the log-std head at its constant (the action
    std stays exp(-2.5)) and move the mean; an 'auto' temperature is refused."""
    from training.asymmetric_sac import ResidualSAC

    m = _filled("hyperparams.fixed_exploration=true", 'hyperparams.ent_coef="0.0"',
                "hyperparams.residual_anchor=5.0")  # fmt: skip
    assert m.ent_coef_optimizer is None
    before = {k: v.clone() for k, v in m.actor.state_dict().items()}
    m.actor_learning_rate = 3e-3
    m.train(20, 32)
    after = m.actor.state_dict()
    assert torch.equal(after["log_std.weight"], before["log_std.weight"])
    assert torch.equal(after["log_std.bias"], before["log_std.bias"])
    assert not torch.equal(after["mu.weight"], before["mu.weight"])
    obs = torch.randn(64, m.observation_space.shape[0])
    with torch.no_grad():
        _, log_std, _ = m.actor.get_action_dist_params(obs)
    assert torch.allclose(log_std, torch.full_like(log_std, -2.5))
    with pytest.raises(ValueError, match="fixed ent_coef"):
        ResidualSAC("MlpPolicy", m.get_env(), fixed_exploration=True)


@pytest.mark.slow
def test_the_grid_trains_and_tests_a_design_with_the_hip_action(tmp_path):
    """``task.trunk_tilt_scale_rad`` through the grid: a 6-dim residual trained, loaded and
    tested, (b) tested beside it in the same 6-dim env (on the legs' frame, through
    `training.residual.base_controller`)."""
    out = tmp_path / "grid"
    cmd = [sys.executable, "-m", "training.tools.rl_grid", "--out", str(out), "--seeds", "0",
           "--preset", "sac-small", "--test-episodes", "2", "--workers", "2",
           "task.trunk_tilt_scale_rad=0.15"]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    arm = json.loads((out / "summary.json").read_text())["arms"]["rl-none-sac-small"]
    assert arm["episodes"] == 2
    from training.config import load_saved_config
    from training.rl_checkpoint import load_model

    cfg, _ = load_saved_config(out / "runs/none-s0/config.yml")
    assert cfg.task.trunk_tilt_scale_rad == 0.15
    model = load_model(out / "runs/none-s0/model.zip", "sac")
    assert model.action_space.shape == (6,)
