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
main process is awake: copied through a shared buffer, or sent over a pipe; and
what a vector step's infos cost each process, pickled (``info_schemas=False``)
or through the info rows of `suralp_env.vector.infos` (`info_paths_us`).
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


def info_paths_us(info: dict, n_envs: int = 2, n: int = 2000, rounds: int = 5) -> dict:
    """Per vector step of ``n_envs`` envs whose step infos are all ``info`` (env 0 in
    the main process, the others in workers), the CPU time [us] of moving and merging
    them: {(api, path): (main process, each worker, the main process's part after the
    workers' replies)}, api "gym" (the merged Gymnasium info) or "sb3" (a list of
    dicts, deep copies as DummyVecEnv's), path "pickle" (pickled in the worker;
    unpickled, then merged by ``_add_info`` or deep copied, in the main process, all
    after the replies), "rows-after" (written into the info rows by each process,
    then merged in one pass or decoded after the replies: the code before the split
    merge) or "rows" (the same, but the merge built and env 0's info decoded before
    the replies, `InfoSchema.merge_start`: only the workers' values after them;
    through SB3 env 0's info is not written into a row but deep-copied as it is,
    `sb3.fresh_payload`, before the replies; needs stable-baselines3).
    Median of ``rounds`` interleaved runs of ``n``, each process's part (and the
    main process's part after the replies) timed on its own in this process."""
    import copy

    from gymnasium.vector import SyncVectorEnv

    from suralp_env.vector.infos import InfoEncoder, SchemaRegistry
    from suralp_env.vector.sb3 import fresh_payload

    venv = SyncVectorEnv.__new__(SyncVectorEnv)  # only for its _add_info
    venv.num_envs = n_envs
    add = venv._add_info
    rows = np.zeros((n_envs, 1 << 13), np.uint8)
    enc = InfoEncoder(rows, np.zeros(n_envs, np.int64), SchemaRegistry(1 << 13))
    objects = [enc.encode(i, info) for i in range(n_envs)]
    schema = enc.learnt[int(enc.ids[0])]
    blob = pickle.dumps(info, protocol=pickle.HIGHEST_PROTOCOL)
    others = range(1, n_envs)
    # a worker's reply beside its rows: its infos' object values (a str, None), if any
    reply = (None, {i: objects[i] for i in others}, None) if objects[0] else None
    reply_blob = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)

    def rows_worker():
        enc.encode(1, info)
        if reply is not None:
            pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)

    def gym_pickle_main():
        out = add({}, info, 0)
        for i in others:
            out = add(out, pickle.loads(blob), i)

    def sb3_pickle_main():
        [copy.deepcopy(info)] + [pickle.loads(blob) for _ in others]

    def reply_loads():
        if reply is not None:
            pickle.loads(reply_blob)

    def gym_after_reply():
        reply_loads()
        schema.merged(rows, objects)

    def sb3_after_reply():
        reply_loads()
        [schema.decode(rows, i, objects[i]) for i in range(n_envs)]

    state = schema.merge_start(rows, objects, 1)

    def gym_split_before():
        enc.encode(0, info)
        return schema.merge_start(rows, objects, 1)

    def gym_split_after():
        reply_loads()
        schema.merge_finish(state, objects, 1)

    def sb3_split_after():
        reply_loads()
        [schema.decode(rows, i, objects[i]) for i in others]

    def both(*fns):
        return lambda: [f() for f in fns]

    send = lambda: pickle.dumps(info, protocol=5)  # noqa: E731
    enc0 = lambda: enc.encode(0, info)  # noqa: E731
    fresh0 = lambda: fresh_payload((info, None))  # noqa: E731
    parts = {  # (main process, worker, main process after the replies)
        ("gym", "pickle"): (gym_pickle_main, send, gym_pickle_main),
        ("sb3", "pickle"): (sb3_pickle_main, send, sb3_pickle_main),
        ("gym", "rows-after"): (both(enc0, gym_after_reply), rows_worker, gym_after_reply),
        ("sb3", "rows-after"): (both(enc0, sb3_after_reply), rows_worker, sb3_after_reply),
        ("gym", "rows"): (both(gym_split_before, gym_split_after), rows_worker, gym_split_after),
        ("sb3", "rows"): (both(fresh0, sb3_split_after), rows_worker, sb3_split_after),
    }
    times: dict = {(k, side): [] for k in parts for side in (0, 1, 2)}
    for _ in range(rounds):
        for k, fns in parts.items():
            for side, fn in enumerate(fns):
                c0 = time.thread_time()
                for _ in range(n):
                    fn()
                times[(k, side)].append(1e6 * (time.thread_time() - c0) / n)
    return {k: tuple(float(np.median(times[(k, side)])) for side in (0, 1, 2)) for k in parts}


def info_paths_table(infos: dict[str, dict], n_envs: int = 2, log=print) -> None:
    """Prints `info_paths_us` of each labelled info as a Markdown table."""
    log(f"\nCPU time of a vector step's infos, {n_envs} envs (env 0 in the main process) [us]:\n")
    log("| env | API | path | main process | of it after the replies | each worker |")
    log("|---|---|---|---|---|---|")
    for label, info in infos.items():
        for (api, path), (main, worker, after) in info_paths_us(info, n_envs).items():
            log(f"| {label} | {api} | {path} | {main:.1f} | {after:.1f} | {worker:.1f} |")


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
