"""`suralp_env.vector`: errors name the env, a dead worker is noticed, close reaps, the
spin-then-block signal keeps its counts."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from suralp_env.vector import SharedMemoryVectorEnv, SubEnvError
from suralp_env.vector.channel import LoadGate, Signal


class Echo(gym.Env):
    """A tiny env: observation = the action, info = the action's dtype and ``pad`` bytes;
    a NaN action raises, ``build_error`` fails in the constructor."""

    observation_space = spaces.Box(-np.inf, np.inf, (3,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

    def __init__(self, pad: int = 0, build_error: bool = False) -> None:
        if build_error:
            raise ValueError("build_error=True")
        self.pad = pad

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, np.float32), {}

    def step(self, action):
        if not np.isfinite(action).all():
            raise ValueError(f"non-finite action {action}")
        info = {"dtype": str(action.dtype), "pad": b"x" * self.pad} if self.pad else {}
        return np.asarray(action, np.float32), 1.0, False, False, info


def _echo(**kw):
    return lambda: Echo(**kw)


def _zeros(n, dtype=np.float32):
    return np.zeros((n, 3), dtype)


def test_an_env_error_names_its_index_and_the_vector_env_stays_usable():
    v = SharedMemoryVectorEnv([_echo()] * 3, workers=1, context="fork")
    try:
        v.reset(seed=0)
        bad = _zeros(3)
        bad[2, 1] = np.nan
        with pytest.raises(SubEnvError, match="env 2 raised ValueError: non-finite") as e:
            v.step(bad)
        assert e.value.index == 2 and isinstance(e.value.__cause__, ValueError)
        assert e.value.pid == v._pool.workers[0].proc.pid
        bad[:] = 0.0
        bad[0, 0] = np.nan  # env 0: in the main process
        with pytest.raises(SubEnvError, match="env 0 raised ValueError.*main process"):
            v.step(bad)
        obs, reward, *_ = v.step(np.full((3, 3), 0.5, np.float32))
        assert (obs == 0.5).all() and (reward == 1.0).all()
    finally:
        v.close()


def test_a_worker_that_fails_to_build_its_env_raises_naming_it():
    with pytest.raises(SubEnvError, match=r"env 1 raised ValueError: build_error=True"):
        SharedMemoryVectorEnv([_echo(), _echo(build_error=True)], context="fork")


def test_a_killed_worker_raises_instead_of_hanging_and_close_reaps():
    v = SharedMemoryVectorEnv([_echo()] * 3, workers=2, context="fork")
    v.reset(seed=0)
    pids = [w.proc.pid for w in v._pool.workers]
    os.kill(pids[1], signal.SIGKILL)
    t0 = time.perf_counter()
    died = r"env 2 \(worker process \d+\) died \(killed by signal 9"
    with pytest.raises(SubEnvError, match=died):
        v.step(_zeros(3))
    assert time.perf_counter() - t0 < 5.0
    with pytest.raises(SubEnvError, match="died"):  # and stays refused
        v.reset()
    v.close()
    for pid in pids:  # reaped: no zombie left behind
        assert not os.path.exists(f"/proc/{pid}")


def test_close_reaps_workers_and_refuses_further_use():
    v = SharedMemoryVectorEnv([_echo()] * 2, context="fork")
    pids = [w.proc.pid for w in v._pool.workers]
    v.close()
    v.close()  # idempotent
    assert all(not os.path.exists(f"/proc/{pid}") for pid in pids)
    with pytest.raises(gym.error.ClosedEnvironmentError):
        v._pool.step_async(_zeros(2))


def test_actions_keep_their_dtype_and_large_infos_take_the_pipe():
    """The env gets the dtype it was given (as in SyncVectorEnv); an info bigger than the
    worker's shared buffer (here 64 bytes) comes back whole over the pipe."""
    v = SharedMemoryVectorEnv([_echo(pad=1000)] * 2, workers=1, context="fork", blob_bytes=64)
    try:
        v.reset(seed=0)
        for dtype in (np.float32, np.float64, np.float32, np.int16):  # changes mid-run
            *_, info = v.step(_zeros(2, dtype))
            assert list(info["dtype"]) == [np.dtype(dtype).name] * 2
            assert list(info["pad"]) == [b"x" * 1000] * 2
        with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
            v.step(_zeros(3))
        with pytest.raises(ValueError, match="numeric array of <= 8-byte items"):
            v.step(_zeros(2, ">f4"))  # non-native, right after a native float32 step
    finally:
        v.close()


def _poster(counter, sem, n):
    s = Signal(memoryview(counter).cast("B").cast("q"), sem, 0)
    for _ in range(n):
        time.sleep(0.0005 if s.seq % 7 == 0 else 0.0)  # some waits outlast the spin
        s.post()


@pytest.mark.parametrize("spin_s", [0.0, 2e-3])
def test_signal_counts_stay_balanced_spinning_or_blocking(spin_s):
    """Every post is consumed by exactly one wait: after n messages the semaphore is 0."""
    ctx = mp.get_context("fork")
    counter, sem = ctx.RawArray("q", 1), ctx.Semaphore(0)
    p = ctx.Process(target=_poster, args=(counter, sem, 200))
    p.start()
    s = Signal(memoryview(counter).cast("B").cast("q"), sem, 0)
    for _ in range(200):
        s.wait(spin_s, 0.05, lambda: None)
    p.join()
    assert s.seq == 200 and sem.get_value() == 0 and not s.pending()


def test_load_gate_closes_when_the_load_leaves_no_free_core(monkeypatch):
    gate = LoadGate(own=2, cores=2, period_s=0.0)
    monkeypatch.setattr(LoadGate, "load", staticmethod(lambda: 2.2))
    assert gate.open()  # our own two processes only
    monkeypatch.setattr(LoadGate, "load", staticmethod(lambda: 4.0))
    assert not gate.open()  # two other busy processes


def test_a_result_that_does_not_pickle_is_an_error_not_a_dead_worker():
    v = SharedMemoryVectorEnv([_echo()] * 2, context="fork")
    try:
        v.set_attr("hook", [None, lambda: None])  # a lambda goes in, cloudpickled ...
        with pytest.raises(SubEnvError, match="env 1 raised .*while pickling the result"):
            v.get_attr("hook")  # ... but does not come back through pickle
        assert v.get_attr("pad") == (0, 0)
    finally:
        v.close()


def test_arguments_and_results_larger_than_a_pipe_buffer_go_through():
    """A 1 MB attribute out and back (a pipe holds 64 KB: the sends must not wait on the
    reader's signal)."""
    v = SharedMemoryVectorEnv([_echo()] * 2, context="fork", blob_bytes=1024)
    try:
        big = np.arange(1 << 17, dtype=np.float64)  # 1 MB
        v.set_attr("big", big)
        assert all(np.array_equal(b, big) for b in v.get_attr("big"))
    finally:
        v.close()


class Hooked(Echo):
    """Echo with a numeric info (``extra``: one key more); on its first step, with
    ``hook``, a lambda (which does not pickle) in a nested dict."""

    def __init__(self, hook: bool, extra: bool = False) -> None:
        super().__init__()
        self.hook, self.extra, self.t = hook, extra, 0

    def step(self, action):
        obs, reward, terminated, truncated, _ = super().step(action)
        self.t += 1
        info = {"t": self.t, "a": np.asarray(action, np.float64)}
        if self.extra:
            info["extra"] = 1.5
        if self.hook and self.t == 1:
            info["nested"] = {"f": lambda: None}
        return obs, reward, terminated, truncated, info


def test_an_info_that_does_not_pickle_is_an_error_and_the_next_steps_are_right():
    """Env 2's first info does not pickle, in the reply that also first announces env 1's
    info schema: the step raises (naming the worker's first env), and the next steps'
    infos (env 1's from its row, under the schema announced again) are SyncVectorEnv's."""
    from gymnasium.vector import SyncVectorEnv
    from vector_compare import assert_identical

    fns = [lambda: Hooked(False, extra=True), lambda: Hooked(False), lambda: Hooked(True)]
    v = SharedMemoryVectorEnv(fns, workers=1, context="fork")  # env 0: another schema
    ref = SyncVectorEnv([fns[0], fns[1], fns[1]])
    try:
        assert_identical(v.reset(seed=0), ref.reset(seed=0))
        with pytest.raises(SubEnvError, match="env 1 raised .*while pickling the result"):
            v.step(_zeros(3))
        ref.step(_zeros(3))
        for t in range(3):
            act = np.full((3, 3), 0.1 * t, np.float32)
            assert_identical(v.step(act), ref.step(act), f"step {t}")
    finally:
        v.close()
        ref.close()
