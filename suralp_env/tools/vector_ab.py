"""`suralp_env.vector`'s own work in two or more checkouts, interleaved in one run:

    python -m suralp_env.tools.vector_ab --tree main=/work/main --tree branch=. \\
        [--env SuralpWalk-v0] [--sessions 3] [--rounds 4] [--steps 300]

For a speed change that must keep every output, the figure that decides is the main
process's CPU time per 2-env vector step outside env 0's step and the waits for the
worker (its "own work", as the ``--vector`` bench counts it), measured for the
checkouts side by side so that the machine's load and the VM's moods hit them alike.
Each checkout's code runs in a process of its own (this file run as a script with
the checkout first on ``PYTHONPATH``, so it needs only `vector_bench.make_vector`
there): one server per (checkout, mode) keeps a live vector env and times a block
of ``--steps`` steps when asked. Blocks are taken in a rotating order, round after
round; each session starts every server anew (new worker processes, new env memory:
a process whose env steps slower stays slower for its life). One env through
``gym-sync`` (in the first checkout) is the baseline of the CPU-bound ratio.

Printed per (checkout, mode): the median rate, the median main-process CPU time per
vector step and the CPU-bound ratio (n x the baseline's CPU per step over it), the
own work (median and range over the blocks), of it the worker signal's post (a
system call when the worker blocks: under load), and the own work without it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np


def _serve(mode: str, env_id: str, n: int) -> None:
    """The server: a live vector env of the checkout on ``PYTHONPATH``; answers "block K"
    lines with JSON [env steps/s, main CPU us, own work us, post us] per vector step."""
    from suralp_env.tools.vector_bench import make_vector

    venv = make_vector(mode, env_id, n)
    gym_api = mode.startswith("gym-")
    space = venv.single_action_space if gym_api else venv.action_space
    actions = np.zeros((n, *space.shape), dtype=space.dtype)
    if gym_api:
        venv.reset(seed=list(range(n)))
    else:
        venv.seed(0)
        venv.reset()
    for _ in range(50):
        venv.step(actions)
    aside, posts = [0.0], [0.0]
    clock = time.thread_time

    def clocked(fn, into):
        def run(*args, **kwargs):
            c = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                into[0] += clock() - c

        return run

    pool = getattr(venv, "_pool", None)
    if pool is not None:
        for env in pool.local.envs:
            env.step, env.reset = clocked(env.step, aside), clocked(env.reset, aside)
        for w in pool.workers:
            w.res.wait = clocked(w.res.wait, aside)
            w.cmd.post = clocked(w.cmd.post, posts)
    print("ready", flush=True)
    for line in sys.stdin:
        if line.startswith("quit"):
            break
        steps = int(line.split()[1])
        for _ in range(5):
            venv.step(actions)
        a0, p0 = aside[0], posts[0]
        c0, t0 = clock(), time.perf_counter()
        for _ in range(steps):
            venv.step(actions)
        wall, cpu = time.perf_counter() - t0, clock() - c0
        own = None if pool is None else 1e6 * (cpu - (aside[0] - a0)) / steps
        post = None if pool is None else 1e6 * (posts[0] - p0) / steps
        print(json.dumps([n * steps / wall, 1e6 * cpu / steps, own, post]), flush=True)
    venv.close()


def _start(tree: str, mode: str, env_id: str, n: int) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([tree, os.environ.get("PYTHONPATH", "")]))
    p = subprocess.Popen(
        [sys.executable, os.path.abspath(__file__), "--serve", mode, env_id, str(n)],
        cwd=tree, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    if p.stdout.readline().strip() != "ready":
        p.kill()
        raise RuntimeError(f"the server of {mode} in {tree} did not start")
    return p


def interleaved(trees: dict[str, str], env_id: str, modes=("gym-shm", "sb3-shm"),
                sessions: int = 3, rounds: int = 4, steps: int = 300) -> dict:  # fmt: skip
    """{(label, mode): (blocks, 4) [rate, CPU us, own us, post us]} of every checkout
    (label -> path) and mode with 2 envs, and (first label, "gym-sync") with 1 env."""
    first = next(iter(trees))
    cells = [(first, "gym-sync", 1)] + [(lab, m, 2) for lab in trees for m in modes]
    res: dict = {(lab, m): [] for lab, m, _ in cells}
    for s in range(sessions):
        procs = {}
        try:
            for lab, mode, n in cells:
                procs[(lab, mode)] = _start(trees[lab], mode, env_id, n)
            keys = list(procs)
            for r in range(rounds):
                k = (r + s) % len(keys)
                order = keys[k:] + keys[:k]
                for key in order[::-1] if r % 2 else order:
                    p = procs[key]
                    p.stdin.write(f"block {steps}\n")
                    p.stdin.flush()
                    res[key].append(json.loads(p.stdout.readline()))
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.stdin.write("quit\n")
                    p.stdin.flush()
                    p.wait(30)
    return {
        k: np.array([[np.nan if x is None else x for x in b] for b in v]) for k, v in res.items()
    }


def ab_table(trees: dict[str, str], env_id: str, log=print, **kwargs) -> dict:
    """Runs `interleaved` and prints its Markdown table; returns its result."""
    load0, t0 = os.getloadavg()[0], time.strftime("%H:%M", time.gmtime())
    got = interleaved(trees, env_id, **kwargs)
    base = np.median(got[(next(iter(trees)), "gym-sync")][:, 1])
    log(f"\n{env_id}, {len(next(iter(got.values())))} interleaved blocks a cell, "
        f"{t0}-{time.strftime('%H:%M', time.gmtime())} UTC, 1-min load "
        f"{load0:.2f}-{os.getloadavg()[0]:.2f}\n")  # fmt: skip
    log(
        "| checkout | mode | steps/s | main CPU us/step | CPU-bound ratio | own work us "
        "(min-max) | of it the post | own without the post |"
    )
    log("|---|---|---|---|---|---|---|---|")
    for (label, mode), v in got.items():
        n = 1 if mode == "gym-sync" else 2
        cells = [f"{np.median(v[:, 0]):.0f}", f"{np.median(v[:, 1]):.1f}",
                 f"{n * base / np.median(v[:, 1]):.2f}x"]  # fmt: skip
        if not np.isnan(v[0, 2]):
            own, post = v[:, 2], v[:, 3]
            cells += [f"{np.median(own):.1f} ({own.min():.1f}-{own.max():.1f})",
                      f"{np.median(post):.1f}", f"{np.median(own - post):.1f}"]  # fmt: skip
        else:
            cells += ["", "", ""]
        log(f"| {label} | {mode} | " + " | ".join(cells) + " |")
    return got


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--serve"]:
        _serve(argv[1], argv[2], int(argv[3]))
        return 0
    from suralp_env.cli import parser, positive_int

    ap = parser("suralp_env.tools.vector_ab", __doc__)
    ap.add_argument(
        "--tree", action="append", required=True, metavar="LABEL=PATH",
        help="a checkout to time (repeat it; the first one's gym-sync is the baseline)",
    )  # fmt: skip
    ap.add_argument("--env", default="SuralpWalk-v0", help="Gymnasium id (module:id allowed)")
    ap.add_argument("--sessions", type=positive_int, default=3, help="server restarts")
    ap.add_argument("--rounds", type=positive_int, default=4, help="rounds a session")
    ap.add_argument("--steps", type=positive_int, default=300, help="vector steps a block")
    args = ap.parse_args(argv)
    trees = {}
    for t in args.tree:
        label, sep, path = t.partition("=")
        if not sep or not label or not os.path.isdir(path):
            ap.error(f"--tree {t!r}: give LABEL=PATH of a checkout")
        trees[label] = os.path.abspath(path)
    ab_table(trees, args.env, sessions=args.sessions, rounds=args.rounds, steps=args.steps)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
