"""`suralp_env.vector`: the same results as Gymnasium's SyncVectorEnv, bit for bit."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv
from vector_compare import action_stream, assert_identical

import suralp_env  # noqa: F401
from suralp_env.vector import SharedMemoryVectorEnv, make_vec
from suralp_env.vector.pool import group_sizes

# random absolute-mode actions fall within ~30 steps; the time limit truncates the rest
WALK = functools.partial(gym.make, "SuralpWalk-v0", action_mode="absolute", max_episode_steps=30)


def _run_both(a, b, steps: int, seed: int = 0) -> int:
    """Step ``a`` and ``b`` with the same actions; assert identical; return episode ends."""
    ends = 0
    for t, act in enumerate(action_stream(a.num_envs, steps, seed)):
        ra, rb = a.step(act), b.step(act)
        assert_identical(ra, rb, f"step {t}")
        ends += int(ra[2].sum() + ra[3].sum())
    return ends


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_matches_sync_vector_env_through_resets(workers):
    """3 envs (main + 1 worker of 2 envs, or 1 env per process): 200 steps with falls and
    time limits, a masked reset, a seeded full reset: observations, rewards, flags and
    infos (keys, masks, dtypes) bit for bit."""
    a = SharedMemoryVectorEnv([WALK] * 3, workers=workers, context="fork")
    b = SyncVectorEnv([WALK] * 3)
    try:
        assert a.workers == workers and a.metadata["autoreset_mode"] == b.metadata["autoreset_mode"]
        assert_identical(a.reset(seed=5), b.reset(seed=5), "reset")
        assert _run_both(a, b, 200) >= 10  # autoresets on the next step, in every process
        mask = np.array([True, False, True])
        ra = a.reset(seed=[1, 2, 3], options={"reset_mask": mask})
        assert_identical(ra, b.reset(seed=[1, 2, 3], options={"reset_mask": mask.copy()}), "mask")
        _run_both(a, b, 20, seed=1)
        assert_identical(a.reset(seed=9), b.reset(seed=9), "reset 2")
        _run_both(a, b, 20, seed=2)
        assert a.get_attr("time_s") == b.get_attr("time_s")
    finally:
        a.close()
        b.close()


@pytest.mark.slow
def test_same_step_autoreset_matches_sync():
    """SAME_STEP: final_obs/final_info in the step that ends an episode, as SyncVectorEnv."""
    a = SharedMemoryVectorEnv([WALK] * 2, context="fork", autoreset_mode="SameStep")
    b = SyncVectorEnv([WALK] * 2, autoreset_mode="SameStep")
    try:
        assert_identical(a.reset(seed=0), b.reset(seed=0))
        assert _run_both(a, b, 100) >= 4
    finally:
        a.close()
        b.close()


@pytest.mark.slow
def test_make_vec_default_start_and_spec():
    """`make_vec`: the default start method (forkserver), one process per core, the spec
    recorded as gymnasium.make_vec does; same steps as gym.make_vec(..., "sync")."""
    a = make_vec("SuralpWalk-v0", 2, max_episode_steps=30, action_mode="absolute")
    b = gym.make_vec("SuralpWalk-v0", 2, vectorization_mode="sync", max_episode_steps=30,
                     action_mode="absolute")  # fmt: skip
    try:
        assert a.spec.id == "SuralpWalk-v0" and a.spec.kwargs["num_envs"] == 2
        assert a.spec.kwargs["action_mode"] == "absolute"
        assert_identical(a.reset(seed=3), b.reset(seed=3))
        _run_both(a, b, 40)
    finally:
        a.close()
        b.close()


def test_group_sizes_give_the_main_process_the_smallest_share():
    assert group_sizes(2, 2) == [1, 1]
    assert group_sizes(4, 2) == [2, 2]
    assert group_sizes(3, 2) == [1, 2]
    assert group_sizes(5, 3) == [1, 2, 2]
    assert group_sizes(3, 1) == [3]


@pytest.mark.slow
def test_vector_bench_pairs_every_cell_with_the_baseline_in_each_round():
    from suralp_env.tools.vector_rounds import paired_rounds, vector_table

    lines: list[str] = []
    modes = ("gym-sync", "gym-shm", "sb3-shm", "gym-shm-block", "sb3-shm-pickle", "independent")
    out = vector_table({"bare": "SuralpWalk-v0"}, (1, 2), modes, steps=5, repeats=2,
                       log=lines.append)  # fmt: skip
    assert set(out) == {("bare", m, n) for m in modes for n in (1, 2)}
    assert out[("bare", "gym-sync", 1)] == 1.0 and min(out.values()) > 0
    assert sum(x.startswith("round ") for x in lines) == 2  # one line a round
    rows = [x for x in lines if x.startswith("| bare | gym-shm |")]
    assert len(rows) == 3  # the ratio table, the main-process CPU table, its own work
    assert rows[0].count("x (") == 2  # a median ratio and its range in every cell
    own = [x for x in lines if x.startswith("| bare | ")][-4:]  # the own-work table
    assert [x.split(" | ")[1] for x in own] == ["gym-shm", "sb3-shm", "gym-shm-block",
                                                "sb3-shm-pickle"]  # fmt: skip
    verdict = [x for x in lines if x.startswith("- bare ")]
    assert len(verdict) == 5 and all("/2 rounds >= 1.7x" in x for x in verdict)
    # the ratio of a round is the rate over that round's baseline
    got = paired_rounds("SuralpWalk-v0", [("gym-shm", 1)], steps=3, rounds=2, rebuild=False)
    base, cell = got[("base", 1)], got[("gym-shm", 1)]
    assert np.allclose(cell["ratio"], np.divide(cell["rate"], base["rate"]))
    assert base["ratio"] == [1.0, 1.0] and len(cell["own"]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("api", ["gym", "sb3"])
def test_vector_trace_lines_up_both_processes_steps_through_resets(api):
    """Causality, whatever the timings: the main process's env step lies inside its vector
    step, and the worker's env step ends before the main process's wait for it does;
    through episode ends (8-step episodes: resets in both processes)."""
    from suralp_env.tools.vector_trace import trace

    d = trace("SuralpWalk-v0", api, steps=40, skip=2, env_kwargs={"max_episode_steps": 8})
    assert all(len(v) in (39, 40) for v in d.values())
    assert (d["main: before its env step"] >= 0).all() and (d["main: after the wait"] >= 0).all()
    assert (d["main: its env step"] > 0).all() and (d["worker: its env step"] > 0).all()
    assert (d["worker: env step end to main's wait end"] >= 0).all()
    inside = d["main: before its env step"] + d["main: its env step"] + d["main: after the wait"]
    assert (inside <= d["vector step"]).all()


def test_shm_bench_modes_map_to_their_options():
    from suralp_env.tools.vector_bench import EXTRA_MODES, shm_options

    assert shm_options("gym-shm") == {} and shm_options("sb3-shm-block") == {"spin_us": 0}
    assert shm_options("gym-shm-spin-pickle") == {"load_gate": False, "info_schemas": False}
    assert "sb3-shm-pickle" in EXTRA_MODES and "independent" in EXTRA_MODES


def test_info_paths_time_both_paths_of_both_apis():
    from suralp_env.tools.ipc_bench import info_paths_us
    from suralp_env.tools.vector_bench import step_info

    got = info_paths_us(step_info("SuralpWalk-v0"), n_envs=3, n=20, rounds=1)
    paths = ("pickle", "rows-after", "rows")
    assert set(got) == {(api, path) for api in ("gym", "sb3") for path in paths}
    assert all(main > 0 and worker > 0 and after > 0 for main, worker, after in got.values())


@pytest.mark.slow
@pytest.mark.parametrize("api", ["gym", "sb3"])
def test_own_parts_add_up_to_the_vector_step_minus_the_env_and_the_wait(api):
    """`vector_own`'s parts of each step are its whole own work: they add up to the own
    total and none is negative; env 0's step is timed on every step, through episode
    ends (resets count as env 0's step). No claim on sizes: wall time moves with load."""
    from suralp_env.tools.vector_own import PARTS, own_parts

    d = own_parts("SuralpWalk-v0", api, steps=60, max_episode_steps=8)
    assert set(d) == set(PARTS) and all(len(v) == 60 for v in d.values())
    assert all((v >= 0).all() for v in d.values())
    assert np.allclose(sum(d[p] for p in PARTS[:4]), d["own total"])
    assert (d["env 0's step"] > 0).all()


@pytest.mark.slow
def test_vector_ab_times_every_checkout_and_mode_in_its_own_processes(tmp_path):
    """Two labels on this checkout: each (checkout, mode) cell gets its blocks (the servers
    run this checkout's code from PYTHONPATH), own work is positive and below the main
    process's CPU per step, and the 1-env baseline has none."""
    from pathlib import Path

    from suralp_env.tools.vector_ab import ab_table

    root = str(Path(__file__).resolve().parents[2])
    lines: list[str] = []
    got = ab_table({"a": root, "b": root}, "SuralpWalk-v0", log=lines.append, sessions=1,
                   rounds=2, steps=10)  # fmt: skip
    assert set(got) == {("a", "gym-sync")} | {(t, m) for t in "ab" for m in ("gym-shm", "sb3-shm")}
    assert all(v.shape == (2, 4) for v in got.values())
    assert np.isnan(got[("a", "gym-sync")][:, 2]).all()
    for key, v in got.items():
        if key[1] != "gym-sync":
            assert ((v[:, 2] > 0) & (v[:, 2] < v[:, 1])).all(), key
    assert sum(line.startswith("| a |") or line.startswith("| b |") for line in lines) == 5
