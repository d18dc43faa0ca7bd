"""What a wake-up across processes costs here: the ``--ipc`` table of
``python -m suralp_env.tools.bench``.

Round trips between this process and one forked child (the child answers each
message at once), median of 3 runs of ``n`` round trips:

- ``pipe``: `multiprocessing.Pipe` send/recv of a 100-float array (what
  `AsyncVectorEnv` and `SubprocVecEnv` pay twice a step);
- ``semaphore``: two `multiprocessing.Semaphore` (a blocking wake-up each way);
- ``spin``: a counter in shared memory each side spins on;
- ``signal``: `suralp_env.vector.channel.Signal` both ways (spin-then-block, as
  the vector env uses it; the semaphore is released but nobody blocks on it).

And the two ways a worker could return a step's ~1 KB pickled info, once the
main process is awake: copied through a shared buffer, or sent over a pipe.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import time

import numpy as np

from suralp_env.vector.channel import Signal


def _counter(raw) -> memoryview:
    return memoryview(raw).cast("B").cast("q")


def _echo(kind: str, objs, n: int) -> None:
    if kind == "pipe":
        conn = objs
        for _ in range(n):
            conn.send(conn.recv())
    elif kind == "semaphore":
        a, b = objs
        for _ in range(n):
            a.acquire()
            b.release()
    elif kind == "spin":
        c = _counter(objs)
        for i in range(1, n + 1):
            while c[0] != i:
                pass
            c[1] = i
    else:
        raw, a, b = objs
        c = _counter(raw)
        recv, send = Signal(c, a, 0), Signal(c, b, 8)
        for _ in range(n):
            recv.wait(0.01, 0.5, lambda: None)
            send.post()


def round_trip_us(kind: str, n: int = 2000) -> float:
    """Mean round trip [us] of ``n`` messages of ``kind`` (see the module doc)."""
    ctx = mp.get_context("fork")
    if kind == "pipe":
        here, there = ctx.Pipe()
        objs, local = there, here
    elif kind == "semaphore":
        objs = local = (ctx.Semaphore(0), ctx.Semaphore(0))
    elif kind == "spin":
        objs = local = ctx.RawArray("q", 2)
    elif kind == "signal":
        objs = local = (ctx.RawArray("q", 16), ctx.Semaphore(0), ctx.Semaphore(0))
    else:
        raise ValueError(f"kind must be pipe, semaphore, spin or signal, got {kind!r}")
    p = ctx.Process(target=_echo, args=(kind, objs, n), daemon=True)
    p.start()
    msg = np.zeros(100)
    t0 = time.perf_counter()
    if kind == "pipe":
        for _ in range(n):
            local.send(msg)
            local.recv()
    elif kind == "semaphore":
        a, b = local
        for _ in range(n):
            a.release()
            b.acquire()
    elif kind == "spin":
        c = _counter(local)
        for i in range(1, n + 1):
            c[0] = i
            while c[1] != i:
                pass
    else:
        c = _counter(local[0])
        send, recv = Signal(c, local[1], 0), Signal(c, local[2], 8)
        for _ in range(n):
            send.post()
            recv.wait(0.01, 0.5, lambda: None)
    spent = time.perf_counter() - t0
    p.join()
    return 1e6 * spent / n


def info_transfer_us(info: dict, n: int = 5000) -> dict[str, float]:
    """Cost [us] of moving one pickled ``info`` to another process's reader once it is
    awake: through a shared buffer (write + read copy) or a pipe (send_bytes + recv_bytes,
    the reader already waiting on the pipe, so no blocking wake-up is counted)."""
    data = pickle.dumps(info, protocol=pickle.HIGHEST_PROTOCOL)
    buf = memoryview(bytearray(1 << 16))
    t0 = time.perf_counter()
    for _ in range(n):
        buf[: len(data)] = data
        bytes(buf[: len(data)])
    shm = 1e6 * (time.perf_counter() - t0) / n
    here, there = mp.get_context("fork").Pipe()
    t0 = time.perf_counter()
    for _ in range(n):  # same process: the syscalls without the wake-up
        here.send_bytes(data)
        there.recv_bytes()
    pipe = 1e6 * (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        pickle.loads(pickle.dumps(info, protocol=pickle.HIGHEST_PROTOCOL))
    pickling = 1e6 * (time.perf_counter() - t0) / n
    return {"bytes": float(len(data)), "shared buffer": shm, "pipe": pipe, "pickle": pickling}


def ipc_table(info: dict, rounds: int = 3, log=print) -> None:
    """Prints the round trips (median of ``rounds`` runs) and the info transfer as Markdown."""
    import os

    log(f"load {os.getloadavg()[0]:.2f}, median of {rounds} runs of 2000 round trips\n")
    log("| link | round trip |")
    log("|---|---|")
    for kind in ("pipe", "semaphore", "spin", "signal"):
        log(f"| {kind} | {np.median([round_trip_us(kind) for _ in range(rounds)]):.1f} us |")
    t = info_transfer_us(info)
    log(f"\none step's info ({t['bytes']:.0f} bytes pickled), once the reader is awake:\n")
    log("| path | us |")
    log("|---|---|")
    for k in ("shared buffer", "pipe", "pickle"):
        what = "pickle + unpickle" if k == "pickle" else f"{k} (write + read)"
        log(f"| {what} | {t[k]:.1f} |")
