"""Env-step throughput of SuralpWalk-v0 against Gymnasium's Humanoid-v5, in one run;
vector envs and the cost of step info.

    python -m suralp_env.tools.bench [--steps 3000] [--repeats 3] [--clock wall|cpu]
    python -m suralp_env.tools.bench --vector [--vector-steps 300] [--vector-repeats 3]
    python -m suralp_env.tools.bench --info

Default: both envs take zero actions on one core; only the time inside ``step()``
counts (resets are excluded, Humanoid-v5 falls often). Each env is timed
``--repeats`` times, interleaved, and the best run of each is kept, which damps
the noise of a shared machine; ``--clock cpu`` times this thread's CPU time
instead of elapsed time (steadier still when other jobs share the cores). The
printed ratio is SuralpWalk-v0 steps/s over Humanoid-v5's.

``--vector``: env steps/s of 1, 2 and 4 copies of the bare and the estimated env
under Gymnasium's sync/async vector envs and SB3's DummyVecEnv/SubprocVecEnv,
as ratios to one env alone (`suralp_env.tools.vector_bench`). ``--info``: the
pickled size and pickle round trip of one step's info at each ``info_level``.
"""

from __future__ import annotations

import os

from suralp_env.cli import parser, positive_int
from suralp_env.rollout import steps_per_second


def main(argv: list[str] | None = None) -> int:
    ap = parser("suralp_env.tools.bench", __doc__)
    ap.add_argument("--steps", type=positive_int, default=3000, help="steps per timed run")
    ap.add_argument("--repeats", type=positive_int, default=3, help="interleaved runs per env")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="what is timed")
    ap.add_argument("--vector", action="store_true", help="the vector-env table instead")
    ap.add_argument("--vector-steps", type=positive_int, default=300, help="vector steps a cell")
    ap.add_argument("--vector-repeats", type=positive_int, default=3, help="rounds, best kept")
    ap.add_argument("--info", action="store_true", help="the step-info cost table instead")
    args = ap.parse_args(argv)
    import suralp_env  # noqa: F401

    if args.vector or args.info:
        from suralp_env.tools.vector_bench import info_table, vector_table

        if args.info:
            info_table()
        if args.vector:
            vector_table(steps=args.vector_steps, repeats=args.vector_repeats)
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
