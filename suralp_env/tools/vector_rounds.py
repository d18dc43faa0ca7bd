"""Paired rounds of vector-env throughput: the ``--vector`` table of
``python -m suralp_env.tools.bench`` and its verdict on issue 16's target.

On this project's machine (a 2-core VM) two runs of the same cell, minutes apart,
differ by up to 0.4x in their ratio to one env, and a best-of-rounds figure per
cell hides how far a ratio holds. So the rounds are interleaved and paired: at
the start of each round every vectorisation of the env is built anew (new worker
processes, new env memory; or once for all rounds, ``rebuild=False``), and every
cell times one block of ``steps`` vector steps (after a few untimed ones, so that
a worker that blocked in between is awake), in an order that rotates from round
to round, and the baseline (one env through `gymnasium.vector.SyncVectorEnv`) is timed at
the start and at the end of the round. A cell's ratio *in that round* is its
steps/s over the geometric mean of the two baseline blocks around it; the table
gives each cell's median ratio over the rounds with its range, and the verdict
says in how many rounds each 2-env shared-memory cell reached the target.

Also per cell, the main process's CPU time per vector step (median of the rounds)
and, for `suralp_env.vector`, its own work (outside its envs' steps and resets and
outside the waits for the workers; `_clock_envs_and_waits`). A
CPU time moves less with other jobs' load than a rate, so the "CPU-bound ratio"
``n x (sync CPU per step) / (main CPU per vector step)`` is printed too: what the
cell would reach if the workers never held the main process up.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import time

import numpy as np

from suralp_env.tools import vector_bench as vb

TARGET = 1.7
"""Issue 16's target: 2 envs at >= 1.7x one sync env."""
WAKE_STEPS = 5
"""Untimed vector steps before each block (wake the workers, warm the caches)."""


class _VectorCell:
    """A live vector env of one (mode, n) whose blocks are timed on demand."""

    def __init__(self, mode: str, env_id: str, n: int, warmup: int = 20) -> None:
        self.mode, self.n = mode, n
        self.venv = vb.make_vector(mode, env_id, n)
        gym_api = mode.startswith("gym-")
        space = self.venv.single_action_space if gym_api else self.venv.action_space
        self.actions = np.zeros((n, *space.shape), dtype=space.dtype)
        if gym_api:
            self.venv.reset(seed=list(range(n)))
        else:
            self.venv.seed(0)
            self.venv.reset()
        for _ in range(warmup):
            self.venv.step(self.actions)
        self.aside = _clock_envs_and_waits(self.venv) if "shm" in mode else None

    def block(self, steps: int) -> tuple[float, float, float | None]:
        """(env steps/s, main CPU us per vector step, own work us or None) of ``steps``."""
        step, a = self.venv.step, self.actions
        for _ in range(WAKE_STEPS):
            step(a)
        aside0 = self.aside[0] if self.aside else 0.0
        c0, t0 = time.thread_time(), time.perf_counter()
        for _ in range(steps):
            step(a)
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        own = None if self.aside is None else 1e6 * (cpu - (self.aside[0] - aside0)) / steps
        return self.n * steps / wall, 1e6 * cpu / steps, own

    def close(self) -> None:
        self.venv.close()


def _clock_envs_and_waits(venv) -> list[float]:
    """Wraps the main process's envs' step/reset and the waits for the workers of a
    `suralp_env.vector` env so that they add their CPU time [s] to the returned list's
    one item."""
    spent = [0.0]
    clock = time.thread_time

    def clocked(fn):
        def run(*args, **kwargs):
            c = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[0] += clock() - c

        return run

    pool = venv._pool
    for env in pool.local.envs:
        env.step, env.reset = clocked(env.step), clocked(env.reset)
    for w in pool.workers:
        w.res.wait = clocked(w.res.wait)
    return spent


def _independent_serve(env_id: str, env_kwargs: dict, barrier, conn) -> None:
    """One process of `_IndependentCell`: step an env of its own for each block asked."""
    import gymnasium as gym

    module, _, name = env_id.rpartition(":")
    if module:
        __import__(module)
    import suralp_env  # noqa: F401  (registers the ids)

    env = gym.make(name, **env_kwargs)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)

    def run(k: int) -> None:
        for _ in range(k):
            terminated, truncated = env.step(zero)[2:4]
            if terminated or truncated:
                env.reset()

    run(20)
    conn.send("ready")
    while (steps := conn.recv()) > 0:
        run(WAKE_STEPS)
        barrier.wait()
        c0, t0 = time.thread_time(), time.perf_counter()
        run(steps)
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        conn.send((steps / wall, 1e6 * cpu / steps))
    env.close()


class _IndependentCell:
    """``n`` processes that each step their own env and never talk ,
    kept alive between blocks: each block starts them together at a barrier."""

    mode = "independent"

    def __init__(self, env_id: str, n: int, **env_kwargs) -> None:
        ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods()
                             else "spawn")  # fmt: skip
        self.n = n
        barrier = ctx.Barrier(n)
        self.procs, self.conns = [], []
        for _ in range(n):
            here, there = ctx.Pipe()
            p = ctx.Process(target=_independent_serve, args=(env_id, env_kwargs, barrier, there),
                            daemon=True)  # fmt: skip
            p.start()
            there.close()
            self.procs.append(p)
            self.conns.append(here)
        for c in self.conns:
            if not c.poll(600) or c.recv() != "ready":
                self.close()
                raise RuntimeError(f"an independent process of {env_id} did not start")
        self.aside = None

    def block(self, steps: int) -> tuple[float, float, None]:
        """(summed steps/s, the busiest process's CPU us per step, None)."""
        for c in self.conns:
            c.send(steps)
        got = [c.recv() for c in self.conns]
        return sum(g[0] for g in got), max(g[1] for g in got), None

    def close(self) -> None:
        for c in self.conns:
            with contextlib.suppress(OSError):
                c.send(0)
        for p in self.procs:
            p.join(10)
            if p.exitcode is None:
                p.kill()
                p.join()
        for c in self.conns:
            c.close()


def _cell(mode: str, env_id: str, n: int):
    return _IndependentCell(env_id, n) if mode == "independent" else _VectorCell(mode, env_id, n)


def paired_rounds(
    env_id: str, cells: list[tuple[str, int]], steps: int, rounds: int, log=None,
    rebuild: bool = True,
):  # fmt: skip
    """Times every (mode, n) of ``cells`` against one `SyncVectorEnv` env in ``rounds``
    interleaved rounds (see the module doc). Returns {(mode, n): {"ratio": [per round],
    "rate": [...], "cpu": [...], "own": [...]}} with the baseline under ("base", 1).

    ``rebuild``: every vector env (the baseline too) is built anew for each round, so
    that the rounds sample new worker processes and new env memory (a process's env
    may step at its own pace for its whole life); else each is built once."""
    keys = [("base", 1), *cells]

    def build() -> dict:
        made: dict = {}
        try:
            for mode, n in keys:
                made[(mode, n)] = _cell("gym-sync" if mode == "base" else mode, env_id, n)
        except BaseException:
            for cell in made.values():
                cell.close()
            raise
        return made

    live = build()
    try:
        out = {k: {"ratio": [], "rate": [], "cpu": [], "own": []} for k in live}
        order = list(cells)
        for r in range(rounds):
            if rebuild and r > 0:
                for cell in live.values():
                    cell.close()
                live = {}
                live = build()
            b0 = live[("base", 1)].block(steps)
            timed = {}
            k = r % len(order) if order else 0
            for key in order[k:] + order[:k]:
                timed[key] = live[key].block(steps)
            b1 = live[("base", 1)].block(steps)
            base = float(np.sqrt(b0[0] * b1[0]))
            timed[("base", 1)] = (base, 0.5 * (b0[1] + b1[1]), None)
            for key, (rate, cpu, own) in timed.items():
                cell = out[key]
                cell["ratio"].append(rate / base)
                cell["rate"].append(rate)
                cell["cpu"].append(cpu)
                if own is not None:
                    cell["own"].append(own)
            if log is not None:
                cells_txt = ", ".join(
                    f"{m} {n}: {out[(m, n)]['ratio'][-1]:.2f}x" for m, n in cells if n > 1
                )
                log(f"round {r + 1}/{rounds} (load {os.getloadavg()[0]:.2f}, one env "
                    f"{base:.0f} steps/s): {cells_txt}")  # fmt: skip
        return out
    finally:
        for cell in live.values():
            cell.close()


def _spread(values: list[float], fmt: str = ".2f") -> str:
    v = np.asarray(values)
    return f"{np.median(v):{fmt}} ({v.min():{fmt}}-{v.max():{fmt}})"


def vector_table(
    env_ids: dict[str, str] | None = None,
    counts: tuple[int, ...] = (1, 2, 4),
    modes: tuple[str, ...] = vb.MODES,
    steps: int = 300,
    repeats: int = 9,
    log=print,
    rebuild: bool = True,
) -> dict[tuple[str, str, int], float]:
    """Median ratio to one sync env of every (env label, mode, count) over ``repeats``
    paired rounds (`paired_rounds`); prints the rounds, a Markdown table of the median
    ratios with their ranges, the CPU tables and the verdict on `TARGET` (via ``log``);
    ``rebuild`` as `paired_rounds`."""
    env_ids = vb.ENV_IDS if env_ids is None else env_ids
    modes = tuple(dict.fromkeys(modes))
    cells = [(m, n) for m in modes for n in counts if (m, n) != ("gym-sync", 1)]
    got: dict[str, dict] = {}
    load = [os.getloadavg()[0]]
    t0 = time.strftime("%H:%M", time.gmtime())
    for label, env_id in env_ids.items():
        built = "every vector env built anew each round" if rebuild else "built once"
        log(f"{label} ({env_id}): {repeats} paired rounds of {steps} vector steps a cell, "
            f"{built}")  # fmt: skip
        got[label] = paired_rounds(env_id, cells, steps, repeats, log=log, rebuild=rebuild)
        load.append(os.getloadavg()[0])
    t1 = time.strftime("%H:%M", time.gmtime())
    log(
        f"\nenv steps/s and the ratio to one env through gym-sync in the same round: "
        f"median (min-max) of "
        f"{repeats} paired rounds, {steps} vector steps a block, zero actions, "
        f"{os.cpu_count()} cores, {t0}-{t1} UTC, 1-min load {min(load):.2f}-{max(load):.2f}\n"
    )
    head = "| env | vectorisation | " + " | ".join(f"{n} envs" for n in counts) + " |"
    rule = "|---|---|" + "---|" * len(counts)
    out: dict[tuple[str, str, int], float] = {}
    log(head)
    log(rule)
    for label in env_ids:
        g = got[label]
        for mode in modes:
            row = []
            for n in counts:
                cell = g[("base", 1)] if (mode, n) == ("gym-sync", 1) else g[(mode, n)]
                out[(label, mode, n)] = float(np.median(cell["ratio"]))
                rate = float(np.median(cell["rate"]))
                r = np.asarray(cell["ratio"])
                row.append(f"{rate:.0f}, {np.median(r):.2f}x ({r.min():.2f}-{r.max():.2f})")
            log(f"| {label} | {mode} | " + " | ".join(row) + " |")
    log("\nmain-process CPU time per vector step [us] and the CPU-bound ratio "
        "(n x one sync env's CPU per step / that), medians of the rounds\n")  # fmt: skip
    log(head)
    log(rule)
    for label in env_ids:
        g = got[label]
        base_cpu = np.asarray(g[("base", 1)]["cpu"])
        for mode in modes:
            row = []
            for n in counts:
                cell = g[("base", 1)] if (mode, n) == ("gym-sync", 1) else g[(mode, n)]
                cpu = np.asarray(cell["cpu"])
                row.append(f"{np.median(cpu):.0f} ({np.median(n * base_cpu / cpu):.2f}x)")
            log(f"| {label} | {mode} | " + " | ".join(row) + " |")
    shm = [m for m in modes if "shm" in m]
    if shm:
        log("\nof which suralp_env.vector's own work (outside the main process's env steps "
            "and its waits for the workers) [us], median (min-max) of the rounds\n")  # fmt: skip
        log(head)
        log(rule)
        for label in env_ids:
            for mode in shm:
                cells_txt = " | ".join(_spread(got[label][(mode, n)]["own"], ".0f") for n in counts)
                log(f"| {label} | {mode} | {cells_txt} |")
    verdict(got, counts, log)
    return out


def verdict(got: dict[str, dict], counts: tuple[int, ...], log=print) -> None:
    """Prints, per env and 2-env shared-memory cell, the median ratio, the rounds at or
    above `TARGET`, and whether the median meets it; the ceiling (`independent`) beside."""
    if 2 not in counts:
        return
    log(f"\nverdict (target: 2 envs >= {TARGET}x one sync env, judged on the median of the "
        "paired rounds)")  # fmt: skip
    for label, g in got.items():
        for (mode, n), cell in g.items():
            if n != 2 or not ("shm" in mode or mode == "independent"):
                continue
            r = np.asarray(cell["ratio"])
            q25, q75 = np.percentile(r, [25, 75])
            hits = int((r >= TARGET).sum())
            state = "ceiling" if mode == "independent" else (
                "met" if np.median(r) >= TARGET else "missed")  # fmt: skip
            log(f"- {label} {mode}: median {np.median(r):.2f}x (quartiles {q25:.2f}-{q75:.2f}), "
                f"{hits}/{len(r)} rounds >= {TARGET}x: {state}")  # fmt: skip
