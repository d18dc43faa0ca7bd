"""The grid through ``--address`` on a real Ray cluster: a head and two worker nodes on loopback.

`training.tools.ray_cluster` starts the nodes (``ray start --head --num-cpus 0``, so
every run executes on a worker node, and ``ray start --address``), runs the tiny
grid through ``python -m training.tools.compare --address``, runs it locally
without Ray, and compares every test episode. Slow (~2 min here: two grids and
three Ray nodes); skipped where Ray or its ``ray`` command is missing.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from training.tools import ray_cluster  # noqa: E402 - after the skip

pytestmark = pytest.mark.slow

TINY = ["--steps", "256", "--test-episodes", "1", "--video-steps", "20"]
TINY += ["hyperparams.n_steps=64", "hyperparams.batch_size=64", "eval.freq=128"]
TINY += ["eval.episodes=1", "task.max_episode_steps=60"]


@pytest.fixture(scope="module")
def checked(tmp_path_factory):
    if ray_cluster._ray_cli() is None:
        pytest.skip("the ray command is not installed")
    out = tmp_path_factory.mktemp("cluster")
    code = ray_cluster.main(["--workers", "2", "--out", str(out), *TINY])
    return code, out


def test_cluster_results_are_identical_to_the_local_run(checked):
    code, out = checked
    check = json.loads((out / "cluster-2w" / "cluster_check.json").read_text())
    assert code == 0 and check["identical"] and check["workers"] == 2
    local = json.loads((out / "local" / "results.json").read_text())
    remote = json.loads((out / "cluster-2w" / "results.json").read_text())
    assert [(r["feedback"], r["seed"]) for r in remote["runs"]] == [
        (r["feedback"], r["seed"]) for r in local["runs"]
    ]
    for r in remote["runs"]:  # the run folders came back where the driver reads them
        assert r["run_dir"].startswith(str(out / "cluster-2w" / "runs"))
        assert (Path(r["run_dir"]) / "model.zip").is_file()
    assert "--address" in (out / "cluster-2w" / "command.txt").read_text()


def test_the_nodes_are_stopped(checked):
    """The three nodes the tool started are gone, with every process of their session."""
    _code, out = checked
    check = json.loads((out / "cluster-2w" / "cluster_check.json").read_text())
    assert len(check["node_pids"]) == 3
    for pid in check["node_pids"]:
        assert not Path(f"/proc/{pid}").exists()
    temp = check["temp_dir"]
    assert not Path(temp).exists()  # removed after a clean stop
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            assert temp not in cmdline.read_bytes().decode(errors="replace")
        except OSError:  # the process ended while we looked
            continue


def test_an_existing_cluster_folder_is_refused(checked, capsys):
    _code, out = checked
    with pytest.raises(SystemExit) as exit_:
        ray_cluster.main(["--workers", "2", "--out", str(out), *TINY])
    assert exit_.value.code == 2
    assert "exists" in capsys.readouterr().err
