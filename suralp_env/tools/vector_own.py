"""Where the main process's own work of a 2-env `suralp_env.vector` step goes:
``python -m suralp_env.tools.bench --vector-own``, or, to profile another checkout's
code with this tool (it uses only pool internals older checkouts have too),
``PYTHONPATH=<checkout> python suralp_env/tools/vector_own.py [--steps 3000]``.

A live vector env of 2 envs (env 0 here, env 1 in a worker) takes zero-action
steps; the pool's step methods, env 0's step and reset, and the wait for the
worker are wrapped so that each vector step's wall time splits into:

- ``step_async``: the actions into shared memory, the worker's signal;
- ``step_local``: env 0's step minus the env's own ``step``/``reset`` (the
  autoreset rule, the stores into shared memory, env 0's info into its row);
- ``collect``: reading the worker's reply, minus the wait for it;
- the front end's own: the rest of ``step``/``step_wait`` (the merged or decoded
  infos, the copies of observations, rewards and flags);

and the own total is the vector step minus env 0's step and the wait. Each part
is given as the median over the steps and the mean: work done every k-th step
(the merge's prebuilt batches, `suralp_env.vector.merge`) shows in the mean
only. ``clock="wall"`` (default) needs a quiet machine: under load a worker woken
by the signal can take the main process's core, and its whole env step then
lands in ``step_async``. ``clock="cpu"`` (``--clock cpu``) times this thread's
CPU time instead, which preemption does not inflate; each of its readings costs
~0.2 us (a system call), ~2.4 us a step spread over the parts.
"""

from __future__ import annotations

import os
import time

import numpy as np

PARTS = (
    "step_async (actions, signal)",
    "step_local minus env 0's step",
    "collect minus the wait",
    "the front end's own (infos, copies)",
    "own total",
    "env 0's step",
    "wait for the worker",
)


def _clocked(obj, name: str, acc: dict, key: str, clock) -> None:
    fn = getattr(obj, name)

    def run(*args, **kwargs):
        t = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[key] += clock() - t

    setattr(obj, name, run)


def own_parts(
    env_id: str, api: str = "gym", steps: int = 3000, clock: str = "wall", **env_kwargs
) -> dict[str, np.ndarray]:
    """{part: (steps,) time [us] per vector step} (`PARTS`) of ``steps`` zero-action steps
    of 2 envs of ``env_id`` (made with ``env_kwargs``) through `suralp_env.vector` (``api``
    "gym" or "sb3"), in wall time or (``clock="cpu"``) this thread's CPU time."""
    if clock not in ("wall", "cpu"):
        raise ValueError(f"clock must be 'wall' or 'cpu', got {clock!r}")
    read = time.perf_counter_ns if clock == "wall" else time.thread_time_ns
    from suralp_env.tools.vector_bench import make_vector

    venv = make_vector(f"{api}-shm", env_id, 2, **env_kwargs)
    try:
        pool = venv._pool
        if len(pool.workers) != 1 or pool.local.stop != 1:
            raise ValueError("needs env 0 here and env 1 in one worker (a machine of 2+ cores)")
        if api == "gym":
            venv.reset(seed=[0, 1])
            space = venv.single_action_space
        else:
            venv.seed(0)
            venv.reset()
            space = venv.action_space
        actions = np.zeros((2, *space.shape), dtype=space.dtype)
        for _ in range(50):
            venv.step(actions)
        acc = dict.fromkeys(("async", "local", "collect", "env", "wait"), 0)
        for name, key in (("step_async", "async"), ("step_local", "local"), ("collect", "collect")):
            _clocked(pool, name, acc, key, read)
        _clocked(pool.local.envs[0], "step", acc, "env", read)
        _clocked(pool.local.envs[0], "reset", acc, "env", read)
        _clocked(pool.workers[0].res, "wait", acc, "wait", read)
        rows = np.zeros((steps, len(PARTS)))
        step = venv.step
        for k in range(steps):
            for key in acc:
                acc[key] = 0
            t0 = read()
            step(actions)
            total = read() - t0
            a = acc
            front = total - a["async"] - a["local"] - a["collect"]
            rows[k] = (a["async"], a["local"] - a["env"], a["collect"] - a["wait"], front,
                       total - a["env"] - a["wait"], a["env"], a["wait"])  # fmt: skip
    finally:
        venv.close()
    return {p: rows[:, j] / 1e3 for j, p in enumerate(PARTS)}


def own_table(env_ids: dict[str, str], apis=("gym", "sb3"), steps: int = 3000, log=print,
              clock: str = "wall") -> dict:  # fmt: skip
    """Prints `own_parts` of each env and API as a Markdown table, median (mean) [us];
    returns {(label, api): parts}."""
    load0, t0 = os.getloadavg()[0], time.strftime("%H:%M", time.gmtime())
    out = {(label, api): own_parts(env_id, api, steps, clock)
           for label, env_id in env_ids.items() for api in apis}  # fmt: skip
    log(f"\nthe main process's work per 2-env vector step [us, {clock} clock], median (mean) "
        f"of {steps} zero-action steps, {t0}-{time.strftime('%H:%M', time.gmtime())} UTC, "
        f"1-min load {load0:.2f}-{os.getloadavg()[0]:.2f}\n")  # fmt: skip
    log("| part | " + " | ".join(f"{label} {api}" for label, api in out) + " |")
    log("|---|" + "---|" * len(out))
    for p in PARTS:
        cells = [f"{np.median(d[p]):.1f} ({d[p].mean():.1f})" for d in out.values()]
        log(f"| {p} | " + " | ".join(cells) + " |")
    return out


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="vector_own.py", description=__doc__)
    ap.add_argument("--steps", type=int, default=3000, help="vector steps per env and API")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="what is timed")
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error(f"--steps must be >= 1, got {args.steps}")
    import suralp_env
    from suralp_env.tools.vector_bench import ENV_IDS

    print(f"suralp_env from {os.path.dirname(suralp_env.__file__)}")
    own_table(ENV_IDS, steps=args.steps, clock=args.clock)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
