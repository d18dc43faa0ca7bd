"""The env's per-step speed work changed no output bit, and the cheaper code paths
agree with their readable definitions."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from step_digests import CASES, run_case

from suralp_env.benchmark import paired_blocks, ratio_summary
from suralp_env.compiled import all_finite, effort_reading, run_substeps, substeps_python
from wrappers.feature_kernels import foot_cops, observation
from wrappers.features import MIN_FOOT_FORCE_N, cop_from_corner_forces, cop_one

_DATA = os.path.join(os.path.dirname(__file__), "data", "step_digests.json")


@pytest.mark.parametrize("name", sorted(CASES))
def test_steps_bit_identical_to_recorded(name):
    """Every reset and step of each case (obs, reward, flags, info, substeps) digests
    as the env did before its overhead was cut (``step_digests.py`` says how the file
    was recorded)."""
    with open(_DATA) as f:
        want = json.load(f)[name]
    got = run_case(name)
    assert len(got) == len(want)
    first = next((i for i, (a, b) in enumerate(zip(got, want, strict=True)) if a != b), None)
    assert first is None, f"case {name}: record {first} (0: the first reset) differs"


def _walking_env(steps: int = 40):
    env = gym.make("SuralpWalk-v0").unwrapped
    env.reset(seed=0)
    for _ in range(steps):
        env.step(np.zeros(12, dtype=np.float32))
    return env


def test_compiled_substeps_are_the_python_loop_bit_for_bit():
    """`run_substeps` (mj_step from compiled code) against the readable loop of
    ``mujoco.mj_step`` calls from the same state, with and without a push."""
    env = _walking_env()
    m = env.model
    twin = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for has_push in (False, True):
        mujoco.mj_copyData(twin, m, env.data)
        targets = env.reference.servo_target[400:410] + rng.normal(0, 0.01, (10, 12))
        push = rng.normal(0, 50.0, (10, 3))
        trunk = env.physics.trunk_body
        got = run_substeps(m, env.data, targets, push, has_push, trunk)
        want = np.empty_like(got)
        substeps_python(m, twin, targets, push, has_push, trunk, want)
        np.testing.assert_array_equal(got, want)
        for name in ("qpos", "qvel", "qacc_warmstart", "ctrl", "xfrc_applied", "time"):
            np.testing.assert_array_equal(getattr(env.data, name), getattr(twin, name), name)


def test_effort_reading_kernel_is_the_numpy_expression():

    rng = np.random.default_rng(1)
    for quantum, noisy in ((0.05, True), (0.0, False), (0.3, False)):
        qd = rng.normal(0, 2.0, (10, 12))
        tau = rng.normal(0, 40.0, (10, 12))
        gain = 1 + rng.normal(0, 0.03, 12)
        noise = rng.normal(0, 1.0, (10, 12)) if noisy else None
        t = np.tanh(qd / 0.01)
        want = t * 2.0
        want += tau
        want += 0.5 * qd
        want *= gain
        if noisy:
            want += noise
        if quantum > 0:
            want = np.rint(want / quantum) * quantum
        got = effort_reading(t, tau, qd, gain, noise, 2.0, 0.5, quantum)
        assert got.tobytes() == want.tobytes()


def test_all_finite_finds_any_bad_value():

    rows, qpos = np.ones((10, 7)), np.ones(5)
    assert all_finite(rows, qpos)
    for bad in (np.nan, np.inf, -np.inf):
        r, q = rows.copy(), qpos.copy()
        r[9, 6] = bad
        assert not all_finite(r, qpos)
        q[0] = bad
        assert not all_finite(rows, q)


def test_cop_of_one_sample_is_the_broadcast_definition():

    rng = np.random.default_rng(2)
    feet = (rng.uniform(-0.1, 0.2, (4, 2)), rng.uniform(-0.1, 0.2, (3, 2)))
    for i in range(2000):
        f = rng.uniform(-5, 400, 7) * (rng.random(7) < 0.8)
        if i % 50 == 0:
            f[i % 7] = np.nan
        one = cop_from_corner_forces(f, feet)
        batch = cop_from_corner_forces(f[None], feet)[0]  # the np.where path
        assert one.tobytes() == batch.tobytes()


def _forces(rng, n, i):
    """Random corner forces (n,) N with zeros of both signs, NaN and infinities."""
    f = rng.uniform(-5, 400, n) * (rng.random(n) < 0.8)
    if i % 7 == 0:
        f[rng.integers(n)] = -0.0
    if i % 13 == 0:
        f[:] = rng.choice([0.0, -0.0], n)
    if i % 50 == 0:
        f[i % n] = (np.nan, np.inf, -np.inf)[i % 3]
    return f


@pytest.mark.parametrize("counts", [(4, 4), (4, 3), (6, 6), (8, 8), (9, 12), (3, 16)])
def test_compiled_cop_is_numpys_bit_for_bit(counts):
    """`feature_kernels.foot_cops` (the force wrappers' CoP and contact totals) against
    `features.cop_one` and numpy's sums: the same bytes, on feet of 3 to 16 points
    (numpy's pairwise summation from 8), signed zeros, NaN and infinities."""
    nr, nl = counts
    rng = np.random.default_rng(nr * 100 + nl)
    feet = (rng.uniform(-0.1, 0.2, (nr, 2)), rng.uniform(-0.1, 0.2, (nl, 2)))
    cop, totals = np.empty(4), np.empty(2)
    with np.errstate(invalid="ignore"):
        for i in range(3000):
            f = _forces(rng, nr + nl, i)
            foot_cops(f, feet[0], feet[1], MIN_FOOT_FORCE_N, cop, totals)
            assert cop.tobytes() == cop_one(f, feet).tobytes(), f
            assert totals.tobytes() == np.array([f[:nr].sum(), f[nr:].sum()]).tobytes(), f


def test_compiled_observation_is_numpys_concatenate_cast_and_clip():
    """`feature_kernels.observation` against the numpy it replaced (concatenate into
    float32, ``np.minimum(np.maximum(x, low), high)``): the same bytes, NaN and signed
    zeros at the bounds included, with and without the contact flags."""
    rng = np.random.default_rng(3)
    n = 61
    low = np.concatenate([np.full(n, -np.inf), np.zeros(8), [-0.11, -0.07, -0.11, -0.07],
                          np.zeros(2)]).astype(np.float32)  # fmt: skip
    high = np.concatenate([np.full(n, np.inf), np.full(8, 5000.0), [0.12, 0.07, 0.12, 0.07],
                           np.ones(2)]).astype(np.float32)  # fmt: skip
    for i in range(3000):
        obs = (rng.normal(size=n) * 10).astype(np.float32)
        forces = _forces(rng, 8, i) * rng.choice([1.0, 20.0])
        cop = rng.normal(size=4) * 0.2
        if i % 17 == 0:
            cop[i % 4], obs[i % n] = np.nan, np.nan
        lo = low.copy()
        if i % 3 == 0:
            lo[n : n + 8] = -0.0
        contact = rng.random(2) < 0.5
        for flags in (contact, contact[:0]):
            m = n + 12 + len(flags)
            want = np.empty(m, dtype=np.float32)
            np.concatenate((obs, forces, cop, flags), out=want, casting="same_kind")
            want = np.minimum(np.maximum(want, lo[:m], out=want), high[:m], out=want)
            got = np.empty(m, dtype=np.float32)
            observation(obs, forces, cop, flags, lo[:m], high[:m], got)
            assert got.tobytes() == want.tobytes()


def test_paired_blocks_and_their_ratio_summary():
    sps = paired_blocks({"a": gym.make("SuralpWalk-v0"), "b": gym.make("SuralpWalk-v0")},
                        blocks=3, steps=4, clock="cpu", warmup=1)  # fmt: skip
    assert set(sps) == {"a", "b"}
    assert all(v.shape == (3,) and (v > 0).all() for v in sps.values())
    r = ratio_summary(np.array([2.0, 4.0, 6.0, 8.0, 10.0]), np.full(5, 2.0))
    assert (r.median, r.q25, r.q75, r.blocks) == (3.0, 2.0, 4.0, 5)
    assert "2.00-4.00" in str(r)
    with pytest.raises(ValueError, match="clock"):
        paired_blocks({}, 1, 1, clock="gpu")
    with pytest.raises(ValueError, match="blocks and steps"):
        paired_blocks({}, 0, 1)


def test_bench_prints_the_median_ratio_and_its_spread(capsys):
    from suralp_env.tools import bench

    assert bench.main(["--steps", "8", "--blocks", "2", "--clock", "cpu"]) == 0
    out = capsys.readouterr().out
    assert "ratio SuralpWalk-v0 / Humanoid-v5" in out and "interquartile range" in out
