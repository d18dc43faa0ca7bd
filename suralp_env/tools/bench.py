"""Env-step throughput of SuralpWalk-v0 against Gymnasium's Humanoid-v5, in one run.

    python -m suralp_env.tools.bench [--steps 3000] [--repeats 3]

Both envs take zero actions on one core; only the time inside ``step()`` counts
(resets are excluded, Humanoid-v5 falls often). Each env is timed ``--repeats``
times, interleaved, and the best run of each is kept, which damps the noise of
a shared machine. The printed ratio is SuralpWalk-v0 steps/s over Humanoid-v5's.
"""

from __future__ import annotations

import argparse

from suralp_env.rollout import steps_per_second


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    import suralp_env  # noqa: F401

    best = {"SuralpWalk-v0": 0.0, "Humanoid-v5": 0.0}
    for _ in range(args.repeats):
        for env_id in best:
            best[env_id] = max(best[env_id], steps_per_second(env_id, args.steps))
    ratio = best["SuralpWalk-v0"] / best["Humanoid-v5"]
    for env_id, sps in best.items():
        print(f"{env_id:16s} {sps:8.0f} steps/s")
    print(
        f"ratio SuralpWalk-v0 / Humanoid-v5: {ratio:.2f} "
        "(SuralpWalk-v0 steps are 10 ms of 1 kHz physics; Humanoid-v5 15 ms of 5 substeps)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
