"""The in-rollout evaluation and the wrapper benchmark run on small presets."""

import numpy as np
import pytest

from wrappers.tools import bench
from wrappers.tools import rollout_accuracy as evaluate


def test_evaluate_table(capsys, tmp_path):
    rows = evaluate.evaluate(2, "paper", None, 0, max_episode_steps=40,
                             push_force_range_n=(100.0, 150.0))  # fmt: skip
    assert len(rows) == 2 and all(r["est_samples"] == 400 for r in rows)
    assert evaluate.main(["--episodes", "1", "--max-steps", "20",
                          "--json", str(tmp_path / "r.json")]) == 0  # fmt: skip
    assert "est_corner_rmse_n" in capsys.readouterr().out


@pytest.mark.slow
def test_bench_runs(capsys):
    assert bench.main(["--steps", "20", "--blocks", "2"]) == 0
    assert "SensorForceObservation" in capsys.readouterr().out


@pytest.mark.slow
def test_push_response_before_and_after_pushes(tmp_path):
    """Undisturbed, the walk follows its schedule and Newton pins the total force;
    after 300 N pushes the contacts leave the schedule."""
    from wrappers.tools import push_response

    r = push_response.rollout_errors("paper", 0, (300.0, 300.0))
    after, before = push_response.windows(r, (0.3, 2.0))
    assert after.any() and before.any() and not (after & before).any()
    assert r["pushed"][before].sum() == 0 and r["pushed"].sum() >= 100
    mg = 114.0 * 9.81
    # the accelerometer sees the whole robot's acceleration: total F_z within 5% mg
    assert np.sqrt(np.mean(r["total"][before] ** 2)) < 0.05 * mg
    assert r["contact_off_plan"][before].mean() < 0.10
    assert r["contact_off_plan"][after].mean() > 2 * r["contact_off_plan"][before].mean()
    out = tmp_path / "p.md"
    args = ["--episodes", "1", "--presets", "paper", "--pushes", "300", "300", "--out", str(out)]
    assert push_response.main(args) == 0
    assert "| paper |" in out.read_text()


def test_push_response_windows_leave_out_the_fall():
    """Synthetic episode: pushes at 1 s and 3 s, a fall ending it at 4 s."""
    from wrappers.tools import push_response

    t = np.arange(4000) / 1000.0
    pushed = ((t >= 1.0) & (t < 1.1)) | ((t >= 3.0) & (t < 3.1))
    r = {"t_s": t, "pushed": pushed, "fell": True}
    after, before = push_response.windows(r, (0.3, 2.0))
    assert np.array_equal(before, (t >= 0.5) & (t < 1.0))
    standing = t < t[-1] - push_response.FALL_MARGIN_S
    window = ((t >= 1.3) & (t < 3.0)) | ((t >= 3.3) & (t < 5.0))
    assert np.array_equal(after, window & standing)
    r["fell"] = False
    assert push_response.windows(r, (0.3, 2.0))[0][-1]  # no fall: the end counts
