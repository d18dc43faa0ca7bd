"""Fast tests of the grid's parts and of the training tools' command lines (no training).

The end-to-end runs (training, resume, the three engines on real runs) are in
``test_pipeline.py`` (slow) and ``test_ray_cluster.py`` (slow).
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import shlex

import pytest

from suralp_env.cli import command_line
from training import engine, grid, grid_report, resume
from training.config import FEEDBACKS, ConfigError, load_config
from training.stats import wilson
from training.train import planned_timesteps

TINY = ["hyperparams.n_steps=64", "vec_env=dummy"]


def test_jobs_are_seed_major_then_conditions_with_their_own_train_command(tmp_path):
    preset = dataclasses.replace(grid.PRESETS["quick"], seeds=(3, 5), steps=256)
    jobs = grid.grid_jobs(preset, tmp_path / "my out", "ppo", TINY)
    assert [(j.seed, j.feedback) for j in jobs] == [(s, fb) for s in (3, 5) for fb in FEEDBACKS]
    job = jobs[1]
    assert job.label == "estimated seed 3"
    assert job.run_dir == str(tmp_path / "my out" / "runs" / "ppo-estimated-s3")
    argv = shlex.split(job.command)  # quoted: the space in the folder survives
    assert argv[:3] == ["python", "-m", "training.tools.train"]
    assert argv[argv.index("--run-dir") + 1] == job.run_dir
    assert argv[-len(job.overrides) :] == list(job.overrides)
    assert "n_timesteps=256" in job.overrides and job.overrides[-2:] == tuple(TINY)
    assert job.config().n_timesteps == 256 and job.config().vec_env == "dummy"


def test_bad_override_fails_before_anything_runs(tmp_path):
    with pytest.raises(ConfigError, match="hyperparams.lr"):
        grid.grid_jobs(grid.PRESETS["quick"], tmp_path, "ppo", ["hyperparams.lr=1"])


def test_command_line_quotes_and_round_trips():
    cmd = command_line("training.tools.compare", ["--out", "a b", "task.x=[1, 2]", "3"])
    assert shlex.split(cmd) == ["python", "-m", "training.tools.compare", "--out", "a b",
                                "task.x=[1, 2]", "3"]  # fmt: skip


@pytest.mark.parametrize("kind", ["sequential", pytest.param("pool", marks=pytest.mark.slow)])
def test_engine_returns_results_in_call_order(kind, capsys):
    calls = [engine.Call(wilson, (k, 10), f"w{k}") for k in (7, 0, 10, 3)]
    eng = engine.Engine(use_ray=False, workers=1 if kind == "sequential" else 2, progress=False)
    assert eng.kind == kind
    assert eng.map(calls) == [wilson(k, 10) for k in (7, 0, 10, 3)]
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "done:" in ln]
    assert len(lines) == 4 and lines[-1].startswith("[4/4] done: ")  # a line per finished call


@pytest.mark.slow  # two spawned processes: ~5 s
def test_engine_pool_raises_a_failed_call():
    calls = [engine.Call(wilson, (1, 10), "ok"), engine.Call(wilson, (11, 10), "bad")]
    with pytest.raises(ValueError, match="falls must be in"):
        engine.Engine(use_ray=False, workers=2, progress=False).map(calls)


def test_workers_must_be_positive(tmp_path):
    with pytest.raises(ValueError, match="workers"):
        grid.run_grid(grid.PRESETS["quick"], tmp_path, use_ray=False, workers=0)


def test_address_without_ray_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(engine, "import_ray", lambda: None)  # as on a machine without Ray
    with pytest.raises(engine.EngineError, match="Ray"):
        grid.run_grid(grid.PRESETS["quick"], tmp_path, address="ray://x:10001")


def test_ray_cpus_follow_the_vec_env():
    assert grid.ray_cpus(load_config("ppo", ["vec_env=dummy"])) == 1
    assert grid.ray_cpus(load_config("ppo", ["vec_env=subproc", "n_envs=3"])) == 3


def test_planned_timesteps_round_up_to_whole_rollouts():
    # PPO: 1024 steps per env x 2 envs per rollout; the yml's budget is a multiple of it
    assert planned_timesteps(load_config("ppo", ["n_timesteps=1024"])) == 2048
    assert planned_timesteps(load_config("ppo", ["n_timesteps=2049"])) == 4096
    assert planned_timesteps(load_config("ppo", ["n_timesteps=4096"])) == 4096
    assert planned_timesteps(load_config("sac", ["n_timesteps=7", "n_envs=2"])) == 8


def test_write_json_replaces_atomically(tmp_path):
    path = tmp_path / "r.json"
    resume.write_json(path, {"a": 1})
    resume.write_json(path, {"a": (2, 3)})
    assert json.loads(path.read_text()) == {"a": [2, 3]}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary file left


def test_a_config_field_added_later_matches_its_default():
    """Runs saved before `task.gravity_source` existed are the default ("truth") runs."""
    cfg = load_config("ppo", TINY)
    saved = resume.jsonable(dataclasses.asdict(cfg))
    del saved["task"]["gravity_source"]  # as written by the older code
    assert resume.with_new_defaults(saved, cfg) == resume.jsonable(dataclasses.asdict(cfg))
    imu = load_config("ppo", [*TINY, "task.gravity_source=imu"])
    assert resume.with_new_defaults(saved, imu) != resume.jsonable(dataclasses.asdict(imu))


def test_finished_result_needs_the_same_config_and_a_model(tmp_path):
    cfg = load_config("ppo", TINY)
    doc = {"feedback": "none", "seed": 0, "config": dataclasses.asdict(cfg), "episodes": []}
    resume.write_json(tmp_path / "test_eval.json", doc)
    assert resume.finished_result(str(tmp_path), cfg, "none", 0) is None  # no best_model.zip
    (tmp_path / "best_model.zip").write_bytes(b"x")
    assert resume.finished_result(str(tmp_path), cfg, "none", 0)["run_dir"] == str(tmp_path)
    assert resume.finished_result(str(tmp_path), cfg, "none", 1) is None
    other = load_config("ppo", [*TINY, "task.max_episode_steps=30"])
    assert resume.finished_result(str(tmp_path), other, "none", 0) is None


def test_paired_table_against_hand_computed_differences():
    base = [{"fell": 1.0, "return": 10.0}, {"fell": 0.0, "return": 20.0},
            {"fell": 1.0, "return": 30.0}]  # fmt: skip
    eps = [{"fell": 0.0, "return": 15.0}, {"fell": 0.0, "return": 20.0},
           {"fell": 1.0, "return": 25.0}]  # fmt: skip
    table = grid_report.paired_table([{"feedback": "sensed", "seed": 0, "episodes": eps}], base)
    # fall change: mean(-1, 0, 0) = -33.3 points, SE std(ddof 1)/sqrt(3) = 33.3 points;
    # return change: mean(5, 0, -5) = 0, SE 5/sqrt(3) = 2.9; one walker-only fall
    assert "| sensed | 3 | -33.3 +- 33.3 | 0.0 +- 2.9 | 0 | 1 |" in table
    assert "| none |" not in table  # no runs, no row


def test_best_runs_pick_the_highest_return_per_condition():
    runs = [{"feedback": fb, "seed": s, "summary": {"return": r}}
            for fb, s, r in [("none", 0, 5.0), ("none", 1, 7.0), ("sensed", 0, 1.0)]]  # fmt: skip
    best = grid_report.best_runs(runs)
    assert list(best) == ["none", "sensed"] and best["none"]["seed"] == 1


@pytest.mark.parametrize(
    ("module", "args", "message"),
    [
        ("training.tools.compare", ["--no-ray", "hyperparams.lr=1"], "hyperparams.lr"),
        ("training.tools.compare", ["--workers", "0"], "expected an integer >= 1, got 0"),
        ("training.tools.compare", ["--seeds", "-1"], "--seeds must be >= 0"),
        ("training.tools.compare", ["--to-docs", "../x"], "--to-docs"),
        ("training.tools.evaluate", ["/nonexistent/run"], "not found"),
        ("training.tools.play", ["/nonexistent/run"], "not found"),
        ("training.tools.train", ["--feedback", "none", "--seed", "-1"], "--seed must be >= 0"),
        ("training.tools.train", ["--feedback", "none", "n_envs=x"], "n_envs"),
        ("training.tools.throughput", ["--steps", "0"], "expected an integer >= 1, got 0"),
        ("training.tools.feedback_report", ["/nonexistent"], "chosen.json"),
    ],
)
def test_user_mistakes_are_one_line_errors(module, args, message, capsys):
    """No traceback: the tool exits with status 2, its usage and one line naming the mistake."""
    with pytest.raises(SystemExit) as exit_:
        importlib.import_module(module).main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert lines[0].startswith(f"usage: python -m {module} ") and "Traceback" not in err
    assert lines[-1].startswith(f"python -m {module}: error: ") and message in lines[-1]


@pytest.mark.parametrize(
    "module",
    [
        "compare",
        "train",
        "evaluate",
        "play",
        "throughput",
        "feedback_experiment",
        "feedback_report",
        "ray_cluster",
    ],  # fmt: skip
)
def test_help_names_the_module_and_the_defaults(module, capsys):
    with pytest.raises(SystemExit) as exit_:
        importlib.import_module(f"training.tools.{module}").main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: python -m training.tools.{module} ")
    assert "(default: " in out
