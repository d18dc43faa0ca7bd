"""Env-step throughput of SuralpWalk-v0 against Gymnasium's Humanoid-v5, in one run;
vector envs and the cost of step info.

    python -m suralp_env.tools.bench [--steps 3000] [--repeats 3] [--clock wall|cpu]
    python -m suralp_env.tools.bench --vector [--vector-steps 300] [--vector-repeats 3]
    python -m suralp_env.tools.bench --info
    python -m suralp_env.tools.bench --ipc

Default: both envs take zero actions on one core; only the time inside ``step()``
counts (resets are excluded, Humanoid-v5 falls often). Each env is timed
``--repeats`` times, interleaved, and the best run of each is kept, which damps
the noise of a shared machine; ``--clock cpu`` times this thread's CPU time
instead of elapsed time (steadier still when other jobs share the cores). The
printed ratio is SuralpWalk-v0 steps/s over Humanoid-v5's.

``--vector``: env steps/s of 1, 2 and 4 copies of the bare and the estimated env
under Gymnasium's sync/async vector envs, SB3's DummyVecEnv/SubprocVecEnv and
`suralp_env.vector` through both APIs (gym-shm, sb3-shm), as ratios to one env
alone (`suralp_env.tools.vector_bench`; ``--vector-modes`` picks some, and adds
``gym-shm-spin``/``gym-shm-block``: spinning whatever the load, never spinning).
``--info``: the pickled size and pickle round trip of one step's info at each
``info_level``. ``--ipc``: round trips of a pipe, a semaphore, a spin on shared
memory and `suralp_env.vector`'s signal between two processes, and what moving
one step's info costs through a shared buffer or a pipe
(`suralp_env.tools.ipc_bench`).
"""

from __future__ import annotations

import argparse
import os

from suralp_env.cli import parser, positive_int
from suralp_env.rollout import steps_per_second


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
    ap.add_argument("--steps", type=positive_int, default=3000, help="steps per timed run")
    ap.add_argument("--repeats", type=positive_int, default=3, help="interleaved runs per env")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="what is timed")
    ap.add_argument("--vector", action="store_true", help="the vector-env table instead")
    ap.add_argument("--vector-steps", type=positive_int, default=300, help="vector steps a cell")
    ap.add_argument("--vector-repeats", type=positive_int, default=3, help="rounds, best kept")
    ap.add_argument(
        "--vector-modes",
        type=modes_list,
        default=None,
        help="comma-separated vectorisations of --vector (default: all)",
    )
    ap.add_argument("--info", action="store_true", help="the step-info cost table instead")
    ap.add_argument("--ipc", action="store_true", help="the inter-process round-trip table")
    args = ap.parse_args(argv)
    import suralp_env  # noqa: F401

    if args.vector or args.info or args.ipc:
        from suralp_env.tools.vector_bench import MODES, info_table, step_info, vector_table

        if args.info:
            info_table()
        if args.ipc:
            from suralp_env.tools.ipc_bench import ipc_table

            ipc_table(step_info("wrappers:SuralpWalkEstimatedForces-v0"))
        if args.vector:
            vector_table(
                modes=tuple(args.vector_modes or MODES),
                steps=args.vector_steps,
                repeats=args.vector_repeats,
            )
        return 0
    best = {"SuralpWalk-v0": 0.0, "Humanoid-v5": 0.0}
    for _ in range(args.repeats):
        for env_id in best:
            sps = steps_per_second(env_id, args.steps, clock=args.clock)
            best[env_id] = max(best[env_id], sps)
    ratio = best["SuralpWalk-v0"] / best["Humanoid-v5"]
    for env_id, sps in best.items():
        print(f"{env_id:16s} {sps:8.0f} steps/s ({args.clock} clock)")
    print(
        f"ratio SuralpWalk-v0 / Humanoid-v5: {ratio:.2f} "
        "(SuralpWalk-v0 steps are 10 ms of 1 kHz physics; Humanoid-v5 15 ms of 5 substeps); "
        f"load {os.getloadavg()[0]:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
