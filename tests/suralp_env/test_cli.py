"""The main-job CLI writes its figures and a summary that meets the walk targets."""

import json

import pytest

from suralp_env.tools import walk


@pytest.mark.slow
def test_walk_cli_writes_figures(tmp_path):
    assert walk.main(["--out", str(tmp_path), "--no-video"]) == 0
    for name in ("feet_trajectories.png", "true_corner_forces.png", "walk_summary.json"):
        assert (tmp_path / name).stat().st_size > 1000 or name.endswith(".json")
    summary = json.loads((tmp_path / "walk_summary.json").read_text())
    assert summary["fell"] is False
    assert summary["contact_agreement_outside_30ms"] >= 0.95
    assert abs(summary["distance_m"] / summary["planned_distance_m"] - 1) < 0.1
