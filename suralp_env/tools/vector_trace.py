"""Where a 2-env `suralp_env.vector` step spends its time, in both processes:
``python -m suralp_env.tools.bench --vector-trace``.

Each env is wrapped in a recorder that writes the start and end of every
``step``/``reset`` (``time.perf_counter_ns``, one clock for every process on
Linux) into a file-backed array that both processes map; the main process also
records each vector step's call and its wait for the worker. Per vector step
that gives, in wall time: the main process's work before its own env's step
(actions into shared memory, the worker's signal), its env's step, its work
after it until it waits (its info into its row), the wait, its work after the
wait (the worker's reply, the merged infos, the copies); and on the worker's
side how long after the main process's env step its own env step starts (the
wake-up), its env step, and how long it idles between steps. The summary says
how much of a vector step is the slower env step, the main process's serial
work and the waiting beyond the slower step.
"""

from __future__ import annotations

import os
import tempfile
import time

import gymnasium as gym
import numpy as np


class _Recorder(gym.Wrapper):
    """Writes (start, end) [ns] of each vector step's env work into row ``slot`` of the
    (2, capacity, 2) int64 array in file ``path``: a step, or a reset after the first
    one (Gymnasium's autoreset), or with ``same_step`` a step and the reset that
    follows it in the same vector step (SB3)."""

    def __init__(self, env: gym.Env, path: str, slot: int, capacity: int, same_step: bool):
        super().__init__(env)
        self.times = np.memmap(path, dtype=np.int64, mode="r+", shape=(2, capacity, 2))
        self.slot, self.k, self.capacity, self.same_step = slot, -1, capacity, same_step

    def _record(self, t0: int) -> None:
        if 0 <= self.k < self.capacity:
            self.times[self.slot, self.k] = (t0, time.perf_counter_ns())
        self.k += 1

    def step(self, action):
        t0 = time.perf_counter_ns()
        out = self.env.step(action)
        self._record(t0)
        return out

    def reset(self, **kwargs):
        t0 = time.perf_counter_ns()
        out = self.env.reset(**kwargs)
        if self.same_step and self.k > 0:  # the end of the step just recorded
            if self.k <= self.capacity:
                self.times[self.slot, self.k - 1, 1] = time.perf_counter_ns()
        else:
            self._record(t0)  # the first reset (the vector env's own) is not a vector step
        return out


class _Factory:
    def __init__(self, env_id, path, slot, capacity, same_step, env_kwargs) -> None:
        self.env_id, self.path, self.slot, self.capacity = env_id, path, slot, capacity
        self.same_step, self.env_kwargs = same_step, env_kwargs

    def __call__(self) -> gym.Env:
        module, _, name = self.env_id.rpartition(":")
        if module:
            __import__(module)
        import suralp_env  # noqa: F401  (registers the ids)

        env = gym.make(name, **self.env_kwargs)
        return _Recorder(env, self.path, self.slot, self.capacity, self.same_step)


def trace(
    env_id: str, api: str = "gym", steps: int = 2000, skip: int = 100,
    env_kwargs: dict | None = None, **options,
) -> dict[str, np.ndarray]:  # fmt: skip
    """Runs ``skip + steps`` zero-action vector steps of 2 envs of ``env_id`` (made with
    ``env_kwargs``) through `suralp_env.vector` (``api`` "gym" or "sb3"; ``options``:
    the pool's) and returns {phase: (steps,) durations [us] of the last ``steps``, or
    (steps - 1,) for the gaps between steps} (see the module doc)."""
    total = skip + steps
    fd, path = tempfile.mkstemp(prefix="vector-trace-", dir="/dev/shm" if os.path.isdir(
        "/dev/shm") else None)  # fmt: skip
    os.close(fd)
    try:
        np.memmap(path, dtype=np.int64, mode="w+", shape=(2, total, 2))[:] = 0
        fns = [_Factory(env_id, path, s, total, api == "sb3", env_kwargs or {}) for s in (0, 1)]
        if api == "gym":
            from suralp_env.vector import SharedMemoryVectorEnv

            venv = SharedMemoryVectorEnv(fns, **options)
            venv.reset(seed=[0, 1])
            space = venv.single_action_space
        else:
            from suralp_env.vector.sb3 import SharedMemoryVecEnv

            venv = SharedMemoryVecEnv(fns, **options)
            venv.seed(0)
            venv.reset()
            space = venv.action_space
        try:
            if len(venv._pool.workers) != 1 or venv._pool.local.stop != 1:
                raise ValueError("the trace needs env 0 here and env 1 in one worker")
            worker = venv._pool.workers[0]
            waits: list[tuple[int, int]] = []
            wait = worker.res.wait

            def timed_wait(*args):
                t0 = time.perf_counter_ns()
                wait(*args)
                waits.append((t0, time.perf_counter_ns()))

            worker.res.wait = timed_wait
            actions = np.zeros((2, *space.shape), dtype=space.dtype)
            calls = np.zeros((total, 2), dtype=np.int64)
            clock = time.perf_counter_ns
            for k in range(total):
                t0 = clock()
                venv.step(actions)
                calls[k] = (t0, clock())
        finally:
            venv.close()
        times = np.array(np.memmap(path, dtype=np.int64, mode="r", shape=(2, total, 2)))
    finally:
        os.unlink(path)
    s = slice(skip, total)
    call, wt = calls[s], np.asarray(waits)[s]
    main, work = times[0, s], times[1, s]
    us = 1e-3
    return {
        "vector step": us * (call[:, 1] - call[:, 0]),
        "main: before its env step": us * (main[:, 0] - call[:, 0]),
        "main: its env step": us * (main[:, 1] - main[:, 0]),
        "main: after it, until the wait": us * (wt[:, 0] - main[:, 1]),
        "main: waiting for the worker": us * (wt[:, 1] - wt[:, 0]),
        "main: after the wait": us * (call[:, 1] - wt[:, 1]),
        "caller, between vector steps": us * (call[1:, 0] - call[:-1, 1]),
        "worker: env step starts after main's by": us * (work[:, 0] - main[:, 0]),
        "worker: its env step": us * (work[:, 1] - work[:, 0]),
        "worker: env step end to main's wait end": us * (wt[:, 1] - work[:, 1]),
        "worker: idle between its env steps": us * (work[1:, 0] - work[:-1, 1]),
        "slower env step": us * np.maximum(main[:, 1] - main[:, 0], work[:, 1] - work[:, 0]),
    }


def trace_table(env_ids: dict[str, str], apis=("gym", "sb3"), steps: int = 2000, log=print,
                **options) -> dict:  # fmt: skip
    """Prints `trace` of each env and API as a Markdown table (median, 10th and 90th
    percentile of each phase) and a summary line; returns {(label, api): trace}."""
    out = {}
    load0, t0 = os.getloadavg()[0], time.strftime("%H:%M", time.gmtime())
    for label, env_id in env_ids.items():
        for api in apis:
            out[(label, api)] = trace(env_id, api, steps, **options)
    log(f"\nwall time per 2-env vector step [us], median (10th-90th percentile) of {steps} "
        f"steps, zero actions, {t0}-{time.strftime('%H:%M', time.gmtime())} UTC, 1-min load "
        f"{load0:.2f}-{os.getloadavg()[0]:.2f}\n")  # fmt: skip
    keys = list(next(iter(out.values())))
    log("| phase | " + " | ".join(f"{lab} {api}" for lab, api in out) + " |")
    log("|---|" + "---|" * len(out))
    for k in keys:
        cells = [f"{np.median(d[k]):.1f} ({np.percentile(d[k], 10):.1f}-"
                 f"{np.percentile(d[k], 90):.1f})" for d in out.values()]  # fmt: skip
        log(f"| {k} | " + " | ".join(cells) + " |")
    for (label, api), d in out.items():
        step, slow = np.median(d["vector step"]), np.median(d["slower env step"])
        serial = np.median(d["main: after the wait"] + d["main: before its env step"])
        log(f"- {label} {api}: a vector step {step:.0f} us = the slower env step {slow:.0f} + "
            f"{step - slow:.0f} (main's time before its step and after the wait {serial:.0f}; "
            f"worker's step {np.median(d['worker: its env step']):.0f} vs main's "
            f"{np.median(d['main: its env step']):.0f})")  # fmt: skip
    return out
