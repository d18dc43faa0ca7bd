"""Config loading and command-line overrides."""

from __future__ import annotations

import pytest

from training.config import (
    ConfigError,
    PPOParams,
    SACParams,
    config_path,
    load_config,
    load_saved_config,
    parse_overrides,
    save_config,
)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_packaged_configs_load(algo):
    cfg = load_config(algo)
    assert cfg.algo == algo
    assert config_path(algo).exists()
    assert isinstance(cfg.hyperparams, PPOParams if algo == "ppo" else SACParams)


def test_ppo_config_matches_the_prototype():
    cfg = load_config("ppo")
    h = cfg.hyperparams
    assert (h.learning_rate, h.n_steps, h.batch_size, h.n_epochs) == (3e-4, 1024, 512, 5)
    assert h.net_arch == [128, 128] and h.log_std_init == -1.6
    assert cfg.normalize.obs and cfg.normalize.reward
    assert cfg.task.push_force_range_n == (250.0, 500.0)


def test_overrides_change_only_what_they_name():
    base = load_config("ppo")
    cfg = load_config(
        "ppo",
        ["hyperparams.learning_rate=1e-4", "task.push_force_range_n=[100, 200]", "n_envs=1"],
    )
    assert cfg.hyperparams.learning_rate == 1e-4
    assert cfg.task.push_force_range_n == (100.0, 200.0)
    assert cfg.n_envs == 1
    assert cfg.hyperparams.n_steps == base.hyperparams.n_steps
    assert cfg.task.friction_range == base.task.friction_range


def test_optional_range_can_be_disabled():
    assert (
        load_config("ppo", ["task.payload_mass_range_kg=null"]).task.payload_mass_range_kg is None
    )


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("hyperparams.learnin_rate=1e-4", "hyperparams.learnin_rate"),
        ("taskk.push_duration_s=0.2", "taskk"),
        ("task.push_force_range_n=300", "task.push_force_range_n"),
        ("n_envs=two", "n_envs"),
        ("n_envs=0", "n_envs"),
        ("vec_env=threads", "vec_env"),
        ("normalize.obs=3", "normalize.obs"),
    ],
)
def test_bad_override_names_the_key(override, key):
    with pytest.raises(ConfigError, match=f"'{key}"):
        load_config("ppo", [override])


def test_sac_key_is_rejected_in_ppo():
    with pytest.raises(ConfigError, match="hyperparams.buffer_size"):
        load_config("ppo", ["hyperparams.buffer_size=1000"])


def test_malformed_override_and_unknown_algo():
    with pytest.raises(ConfigError, match="key=value"):
        parse_overrides(["learning_rate"])
    with pytest.raises(ConfigError, match="algo"):
        load_config("dqn")


def test_bad_key_in_a_file(tmp_path):
    path = tmp_path / "bad.yml"
    path.write_text("SuralpWalk-v0:\n  n_timestep: 10\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="'n_timestep'"):
        load_config("ppo", path=path)


def test_saved_config_round_trips(tmp_path):
    cfg = load_config("ppo", ["task.friction_range=[0.5, 0.9]"])
    save_config(cfg, tmp_path / "config.yml", feedback="sensed", seed=3)
    back, meta = load_saved_config(tmp_path / "config.yml")
    assert back == cfg
    assert meta == {"feedback": "sensed", "seed": 3}
