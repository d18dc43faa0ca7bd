"""The in-rollout evaluation and the wrapper benchmark run on small presets."""

from wrappers import bench, evaluate


def test_evaluate_table(capsys, tmp_path):
    rows = evaluate.evaluate(2, "paper", None, 0, max_episode_steps=40,
                             push_force_range_n=(100.0, 150.0))  # fmt: skip
    assert len(rows) == 2 and all(r["est_samples"] == 400 for r in rows)
    assert evaluate.main(["--episodes", "1", "--max-steps", "20",
                          "--json", str(tmp_path / "r.json")]) == 0  # fmt: skip
    assert "est_corner_rmse_n" in capsys.readouterr().out


def test_bench_runs(capsys):
    assert bench.main(["--steps", "20", "--repeats", "1"]) == 0
    assert "SensorForceObservation" in capsys.readouterr().out
