"""End to end: `training.tools.compare` with a tiny budget, all three conditions.

Slow: it trains nine tiny PPO runs (the grid sequentially, in a 2-process pool and
through local Ray), a SAC run and a PPO run through the train CLI. The fast tests of
the same modules (engine, jobs, tables, resume keys, CLI errors) are in
``test_grid.py``.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from training import grid, grid_report
from training.config import FEEDBACKS, load_saved_config
from training.envs import make_env
from training.policy import load_run
from training.tools import compare
from training.train import RUN_FILES, planned_timesteps

pytestmark = pytest.mark.slow

TINY = [
    "--steps",
    "256",
    "--test-episodes",
    "1",
    "--video-steps",
    "20",
    "--no-ray",
    "hyperparams.n_steps=64",
    "hyperparams.batch_size=64",
    "eval.freq=128",
    "eval.episodes=1",
    "task.max_episode_steps=60",
    "vec_env=dummy",
]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    assert compare.main(["--preset", "quick", "--out", str(out), *TINY]) == 0
    return out


def test_run_folders_hold_everything(report):
    for fb in ("none", "estimated", "sensed"):
        run = report / "runs" / f"ppo-{fb}-s0"
        for name in RUN_FILES:
            assert (run / name).is_file(), f"{run} lacks {name}"
        assert any((run / "tb").rglob("events.out.tfevents.*"))
        cfg, meta = load_saved_config(run / "config.yml")
        assert meta == {"feedback": fb, "seed": 0}
        assert cfg.n_timesteps == 256 and cfg.hyperparams.n_steps == 64
        command = (run / "command.txt").read_text()
        assert command.startswith("python -m training.tools.train ")
        assert "--feedback " + fb in command
        evals = np.load(run / "evaluations.npz")
        assert len(evals["timesteps"]) >= 1 and evals["falls"].shape == evals["results"].shape


def test_table_and_report(report):
    table = (report / "results.md").read_text()
    for row in ("| none | 1 |", "| estimated | 1 |", "| sensed | 1 |", "| zero action"):
        assert row in table
    doc = json.loads((report / "results.json").read_text())
    assert len(doc["runs"]) == 3
    for r in doc["runs"]:
        s = r["summary"]
        assert np.isfinite(s["return"]) and 0.0 <= s["fell"] <= 1.0
        assert s["est_corner_rmse_n"] > 0  # the estimator ran in every condition's rollouts
    assert (report / "curves.png").stat().st_size > 0
    for fb in ("none", "estimated", "sensed"):
        assert (report / "videos" / f"{fb}.gif").stat().st_size > 0
    assert "training.tools.compare" in (report / "command.txt").read_text()


@pytest.mark.parametrize("which", ["best", "final"])
def test_saved_policy_loads_and_acts(report, which):
    run = load_run(report / "runs" / "ppo-sensed-s0", which)
    policy = run.policy()
    env = make_env(run.feedback, run.config.task, render_mode="rgb_array", width=64, height=48)
    try:
        obs, _ = env.reset(seed=0)
        for _ in range(3):
            action = policy(obs)
            assert action.shape == (4,) and np.all(np.abs(action) <= 1.0)
            obs, *_ = env.step(action)
        assert env.render().shape == (48, 64, 3)
    finally:
        env.close()


def _episodes(results):
    return {(r["feedback"], r["seed"]): r["episodes"] for r in results}


def test_rerun_reads_finished_runs_back(report):
    """The same grid on the same folder trains nothing again and returns the same rows."""
    doc = json.loads((report / "results.json").read_text())
    model = report / "runs" / "ppo-estimated-s0" / "best_model.zip"
    before = model.stat().st_mtime_ns
    again = grid.run_grid(*_tiny_grid(report), use_ray=False)
    assert model.stat().st_mtime_ns == before
    assert _episodes(again) == _episodes(doc["runs"])


def test_rerun_of_the_whole_comparison_redoes_nothing(report):
    """Run folders, the zero-action episodes and the videos are all read back."""
    made = [report / "zero_action.json", *sorted((report / "videos").glob("*.gif"))]
    made += sorted((report / "runs").glob("*/best_model.zip"))
    assert len(made) == 7  # 1 + 3 videos + 3 runs
    before = [f.stat().st_mtime_ns for f in made]
    table = (report / "results.md").read_text()
    assert compare.main(["--preset", "quick", "--out", str(report), *TINY]) == 0
    assert [f.stat().st_mtime_ns for f in made] == before
    again = (report / "results.md").read_text()
    # the same figures (training frames/s are read from the same train_time.txt)
    assert again == table


def test_table_reports_training_throughput(report):
    doc = json.loads((report / "results.json").read_text())
    rows = {}  # condition -> last cell of its row in the first (per-condition) table
    for line in (report / "results.md").read_text().splitlines():
        if line.startswith("| ") and " | 1 | " in line:
            rows.setdefault(line.split(" | ")[0].strip("| "), line.rstrip(" |").split(" | ")[-1])
    for r in doc["runs"]:
        fps = grid_report.frames_per_s(r)
        assert fps > 0 and rows[r["feedback"]] == f"{fps:.0f}"  # one seed: the mean is the run


def test_results_made_by_older_code_are_tested_again_not_retrained(report, tmp_path):
    """A test_eval.json without today's episode keys: the policy is kept, its test rerun."""
    import shutil

    run = tmp_path / "ppo-none-s0"
    shutil.copytree(report / "runs" / "ppo-none-s0", run)
    doc = json.loads((run / "test_eval.json").read_text())
    for row in doc["episodes"]:
        del row["est_corner_rmse_quiet_n"]
    (run / "test_eval.json").write_text(json.dumps(doc))
    model_time = (run / "best_model.zip").stat().st_mtime_ns
    preset, _out, algo, extra = _tiny_grid(report)
    job = grid.grid_jobs(preset, tmp_path, algo, extra)[0]
    out = grid.run_job(dataclasses.replace(job, run_dir=str(run)))
    assert (run / "best_model.zip").stat().st_mtime_ns == model_time
    assert (
        out["episodes"] == json.loads((report / "results.json").read_text())["runs"][0]["episodes"]
    )


def test_changed_config_is_not_read_back(report, tmp_path):
    """A finished run made with other settings is trained again, not reused."""
    import shutil

    shutil.copytree(report / "runs", tmp_path / "runs")
    preset, _out, algo, extra = _tiny_grid(report)
    extra = [*extra, "task.max_episode_steps=30"]
    preset = dataclasses.replace(preset, seeds=(0,))
    model = tmp_path / "runs" / "ppo-none-s0" / "best_model.zip"
    before = model.stat().st_mtime_ns
    overrides = tuple(grid.grid_overrides(preset, extra))
    grid.run_job(grid.GridJob(algo, overrides, "none", 0, str(model.parent), 1))
    assert model.stat().st_mtime_ns != before


def _tiny_grid(out):
    """run_grid arguments equal to the `report` fixture's TINY command line."""
    overrides = [a for a in TINY if "=" in a]
    preset = dataclasses.replace(grid.PRESETS["quick"], steps=256, test_episodes=1, video_steps=20)
    return preset, out, "ppo", overrides


@pytest.mark.parametrize("engine", ["pool", "ray"])
def test_parallel_engines_give_the_sequential_results(report, tmp_path, engine):
    """Two local processes, or Ray tasks, train and test exactly what the sequential path did."""
    if engine == "ray":
        pytest.importorskip("ray")
    preset, _out, algo, extra = _tiny_grid(report)
    results = grid.run_grid(preset, tmp_path, algo, extra, use_ray=engine == "ray", workers=2)
    doc = json.loads((report / "results.json").read_text())
    assert [(r["feedback"], r["seed"]) for r in results] == [(fb, 0) for fb in FEEDBACKS]
    assert _episodes(results) == _episodes(doc["runs"])


def test_play_and_evaluate_clis(report, tmp_path, capsys):
    from training.tools import evaluate, play

    run = report / "runs" / "ppo-none-s0"
    gif = tmp_path / "p.gif"
    assert play.main([str(run), "--video", str(gif), "--steps", "12", "--width", "64"]) == 0
    assert gif.stat().st_size > 0
    assert evaluate.main([str(run), "--episodes", "1", "--pushes", "0", "--no-estimator"]) == 0
    assert "fell" in capsys.readouterr().out


def test_train_cli_sac(tmp_path):
    from training.tools import train

    run = tmp_path / "sac"
    args = ["--algo", "sac", "--feedback", "none", "--seed", "1", "--steps", "120"]
    args += ["--run-dir", str(run), "--no-progress", "hyperparams.learning_starts=60"]
    args += ["hyperparams.batch_size=32", "eval.freq=120", "eval.episodes=1"]
    args += ["task.max_episode_steps=40", "vec_env=dummy", "n_envs=1"]
    assert train.main(args) == 0
    for name in RUN_FILES:
        assert (run / name).is_file()
    assert "--algo sac" in (run / "command.txt").read_text()
    loaded = load_run(run, "final")
    assert loaded.config.algo == "sac" and loaded.seed == 1
    obs = np.zeros(loaded.model.observation_space.shape, dtype=np.float32)
    assert loaded.policy()(obs).shape == (4,)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_throughput_cli_times_both_algorithms(algo, capsys):
    from training.tools import throughput

    args = ["--algo", algo, "--steps", "64", "--vec-env", "dummy", "--feedback", "none"]
    args += ["task.max_episode_steps=30"]
    args += (
        ["hyperparams.n_steps=32", "hyperparams.batch_size=32"]
        if algo == "ppo"
        else ["hyperparams.learning_starts=32", "hyperparams.batch_size=16"]
    )
    assert throughput.main(args) == 0
    out = capsys.readouterr().out
    assert f"{algo.upper()}, " in out
    fps = float(out.split("| dummy | ")[1].split(" |")[0])
    assert fps > 0


def test_more_test_episodes_retest_the_saved_policy(report, tmp_path):
    import shutil

    run = tmp_path / "ppo-sensed-s0"
    shutil.copytree(report / "runs" / "ppo-sensed-s0", run)
    model_time = (run / "best_model.zip").stat().st_mtime_ns
    preset, _out, algo, extra = _tiny_grid(report)
    job = grid.grid_jobs(preset, tmp_path, algo, extra)[2]  # sensed, seed 0
    assert job.feedback == "sensed"
    out = grid.run_job(dataclasses.replace(job, run_dir=str(run), test_episodes=2))
    assert (run / "best_model.zip").stat().st_mtime_ns == model_time  # not retrained
    first = json.loads((report / "results.json").read_text())["runs"][2]["episodes"][0]
    assert len(out["episodes"]) == 2 and out["episodes"][0] == first


def test_train_progress_bar_ends_at_its_total(tmp_path, capsys):
    """PPO stops at the end of a rollout: 100 steps with 2 envs x 64 are 128, and so is the bar."""
    from training.tools import train

    run = tmp_path / "ppo"
    args = ["--feedback", "none", "--steps", "100", "--run-dir", str(run)]
    args += ["hyperparams.n_steps=64", "hyperparams.batch_size=64", "eval.freq=128"]
    args += ["eval.episodes=1", "task.max_episode_steps=40", "vec_env=dummy"]
    assert train.main(args) == 0
    cfg, _ = load_saved_config(run / "config.yml")
    assert planned_timesteps(cfg) == 128
    assert "steps 128\n" in (run / "train_time.txt").read_text()
    err = capsys.readouterr().err
    assert "128/128" in err and "/100" not in err
