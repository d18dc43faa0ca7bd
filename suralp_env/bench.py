"""Env-step throughput of SuralpWalk-v0 against Gymnasium's Humanoid-v5, in one run.

    python -m suralp_env.bench [--steps 3000] [--repeats 3]

Both envs take zero actions on one core; only the time inside ``step()`` counts
(resets are excluded, Humanoid-v5 falls often). Each env is timed ``--repeats``
times, interleaved, and the best run of each is kept, which damps the noise of
a shared machine. The printed ratio is SuralpWalk-v0 steps/s over Humanoid-v5's.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np


def steps_per_second(env: str | gym.Env, steps: int, seed: int = 0, **kwargs) -> float:
    """Env steps per second under zero action, time inside step() only.

    Args:
        env: an env id (made with ``kwargs``) or an env instance (closed afterwards).
    """
    env = gym.make(env, **kwargs) if isinstance(env, str) else env
    env.reset(seed=seed)
    action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    for _ in range(20):  # warm up caches
        env.step(action)
    spent = 0.0
    for _ in range(steps):
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(action)
        spent += time.perf_counter() - t0
        if term or trunc:
            env.reset()
    env.close()
    return steps / spent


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
