"""The evaluation and benchmark entry points run end to end on small presets."""

import json

import pytest

from estimator.tools import bench
from estimator.tools import walk_accuracy as evaluate


@pytest.mark.slow
def test_evaluate_writes_table_and_figures(tmp_path):
    assert evaluate.main(["--out", str(tmp_path), "--variants", "paper,pinv-baseline",
                          "--plots", "paper", "--max-steps", "80"]) == 0  # fmt: skip
    table = (tmp_path / "estimator_accuracy.md").read_text()
    assert "| paper |" in table and "| pinv-baseline |" in table
    res = json.loads((tmp_path / "estimator_accuracy.json").read_text())
    assert res["paper"]["share_negative_force"] == 0.0
    assert (tmp_path / "fig6_7_paper.png").stat().st_size > 10_000


@pytest.mark.slow
def test_bench_prints_ratios(capsys):
    assert bench.main(["--seconds", "0.3", "--variants", "paper", "--backends", "daqp"]) == 0
    out = capsys.readouterr().out
    assert "mj_step" in out and "daqp" in out
