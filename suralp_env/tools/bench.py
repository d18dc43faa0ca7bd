"""Env-step throughput of SuralpWalk-v0 against Gymnasium's Humanoid-v5, in one run;
vector envs and the cost of step info.

    python -m suralp_env.tools.bench [--steps 3000] [--blocks 30] [--clock wall|cpu]
    python -m suralp_env.tools.bench --vector [--vector-steps 300] [--vector-repeats 9]
    python -m suralp_env.tools.bench --vector-trace [--vector-steps 1000]
    python -m suralp_env.tools.bench --vector-own [--vector-steps 3000] [--clock cpu]
    python -m suralp_env.tools.bench --info
    python -m suralp_env.tools.bench --ipc

Default: both envs take zero actions on one core; only the time inside ``step()``
counts (resets are excluded, Humanoid-v5 falls often). The ``--steps`` of each env
are timed in ``--blocks`` short blocks, interleaved (a SuralpWalk-v0 block, a
Humanoid-v5 block, the order alternating; `suralp_env.benchmark.paired_blocks`),
and the ratio SuralpWalk-v0 / Humanoid-v5 steps/s is taken per pair of blocks: the
printed figure is its median with its interquartile range, so one run on a shared
machine says both the ratio and how far it holds. ``--clock cpu`` times this
thread's CPU time instead of elapsed time (steadier still when other jobs share
the cores).

``--vector``: env steps/s of 1, 2 and 4 copies of the bare and the estimated env
under Gymnasium's sync/async vector envs, SB3's DummyVecEnv/SubprocVecEnv and
`suralp_env.vector` through both APIs (gym-shm, sb3-shm), as ratios to one env
through ``gym-sync`` timed in the same round: ``--vector-repeats`` paired rounds
interleave the cells (each vector env built anew for each round, or once with
``--vector-keep-envs``), and each cell's median ratio
over the rounds is printed with its range, then the verdict on issue 16's target
(2 envs >= 1.7x; `suralp_env.tools.vector_rounds`). ``--vector-modes`` picks some
and adds variants (`suralp_env.tools.vector_bench.EXTRA_MODES`: ``-spin``,
``-block``, ``-pickle``, and ``independent``, the ceiling).
``--vector-trace``: where a 2-env `suralp_env.vector` step spends its wall time in
each process, through both APIs, over ``--vector-steps`` steps
(`suralp_env.tools.vector_trace`: the main process's work before and after its env
step, its wait, the worker's wake-up, step and idle time).
``--vector-own``: the main process's own work per 2-env step split into its parts
(`suralp_env.tools.vector_own`: the actions and signal, env 0's step rule and info
row, reading the reply, the merged or decoded infos and copies), medians and means.
``--info``: the pickled size and pickle round trip of one step's info at each
``info_level``. ``--ipc``: round trips of a pipe, a semaphore, a spin on shared
memory and `suralp_env.vector`'s signal between two processes, and what moving
one step's info costs through a shared buffer or a pipe, and each process's CPU
time for a 2-env step's infos on each path, with the main process's part after the
workers' replies (`suralp_env.tools.ipc_bench`).
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from suralp_env.cli import parser, positive_int


def modes_list(text: str) -> list[str]:
    """An argparse type: a comma-separated subset of `vector_bench.MODES` and
    `vector_bench.EXTRA_MODES`."""
    from suralp_env.tools.vector_bench import EXTRA_MODES, MODES

    names = [t for t in text.split(",") if t]
    bad = [n for n in names if n not in MODES + EXTRA_MODES]
    if bad or not names:
        allowed = ", ".join(MODES + EXTRA_MODES)
        raise argparse.ArgumentTypeError(f"{text!r}: give a comma-separated subset of {allowed}")
    return names


def main(argv: list[str] | None = None) -> int:
    ap = parser("suralp_env.tools.bench", __doc__)
    ap.add_argument("--steps", type=positive_int, default=3000, help="timed steps per env")
    ap.add_argument("--blocks", type=positive_int, default=30, help="interleaved blocks per env")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="what is timed")
    ap.add_argument("--vector", action="store_true", help="the vector-env table instead")
    ap.add_argument("--vector-steps", type=positive_int, default=300, help="vector steps a cell")
    ap.add_argument("--vector-repeats", type=positive_int, default=9, help="paired rounds")
    ap.add_argument(
        "--vector-keep-envs",
        action="store_true",
        help="build each vector env once for all rounds (default: anew each round)",
    )
    ap.add_argument(
        "--vector-modes",
        type=modes_list,
        default=None,
        help="comma-separated vectorisations of --vector (default: all)",
    )
    ap.add_argument(
        "--vector-counts",
        type=lambda t: tuple(positive_int(x) for x in t.split(",")),
        default=(1, 2, 4),
        help="comma-separated env counts of --vector (default: 1,2,4)",
    )
    ap.add_argument(
        "--vector-trace",
        action="store_true",
        help="where a 2-env suralp_env.vector step spends its time, in both processes",
    )
    ap.add_argument(
        "--vector-own",
        action="store_true",
        help="the parts of the main process's own work per 2-env suralp_env.vector step",
    )
    ap.add_argument("--info", action="store_true", help="the step-info cost table instead")
    ap.add_argument("--ipc", action="store_true", help="the inter-process round-trip table")
    args = ap.parse_args(argv)
    import suralp_env  # noqa: F401

    if args.vector or args.info or args.ipc or args.vector_trace or args.vector_own:
        from suralp_env.tools.vector_bench import MODES, info_table, step_info
        from suralp_env.tools.vector_rounds import vector_table

        if args.info:
            info_table()
        if args.ipc:
            from suralp_env.tools.ipc_bench import info_paths_table, ipc_table

            estimated = step_info("wrappers:SuralpWalkEstimatedForces-v0")
            ipc_table(estimated)
            info_paths_table({"bare": step_info("SuralpWalk-v0"), "estimated": estimated})
        if args.vector_trace:
            from suralp_env.tools.vector_bench import ENV_IDS
            from suralp_env.tools.vector_trace import trace_table

            trace_table(ENV_IDS, steps=args.vector_steps)
        if args.vector_own:
            from suralp_env.tools.vector_bench import ENV_IDS
            from suralp_env.tools.vector_own import own_table

            own_table(ENV_IDS, steps=args.vector_steps, clock=args.clock)
        if args.vector:
            vector_table(
                counts=args.vector_counts,
                modes=tuple(args.vector_modes or MODES),
                steps=args.vector_steps,
                repeats=args.vector_repeats,
                rebuild=not args.vector_keep_envs,
            )
        return 0
    import gymnasium as gym

    from suralp_env.benchmark import paired_blocks, ratio_summary

    ids = ("SuralpWalk-v0", "Humanoid-v5")
    sps = paired_blocks({i: gym.make(i) for i in ids}, args.blocks,
                        max(1, args.steps // args.blocks), clock=args.clock)  # fmt: skip
    for env_id in ids:
        q25, med, q75 = np.percentile(sps[env_id], [25, 50, 75])
        print(f"{env_id:16s} {med:8.0f} steps/s median of the blocks (quartiles {q25:.0f}-"
              f"{q75:.0f}; {args.clock} clock)")  # fmt: skip
    print(
        f"ratio SuralpWalk-v0 / Humanoid-v5: {ratio_summary(sps[ids[0]], sps[ids[1]])} "
        "(SuralpWalk-v0 steps are 10 ms of 1 kHz physics; Humanoid-v5 15 ms of 5 substeps); "
        f"load {os.getloadavg()[0]:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
