"""Env steps/s with each force observation, as ratios to the bare env, in one run.

    python -m wrappers.tools.bench [--steps 500] [--preset effort-aware]

Times ``step()`` only (zero action), best of ``--repeats`` interleaved runs:
the bare ``SuralpWalk-v0``, `SensorForceObservation` (realistic sensors) and
`EstimatedForceObservation` with the estimator at 1 kHz on the compiled core
(the default, one ``update_arrays`` call per step), on the Python reference with
daqp and on the persistent OSQP path. Targets (issue 12): the estimated-force env
(``effort-aware``) at >= 0.6x the bare env, the sensed one at >= 0.9x.
"""

from __future__ import annotations

import argparse
import dataclasses
import os

import suralp_env
from estimator import ConfigError, EstimatorConfig
from suralp_env.rollout import steps_per_second
from wrappers import EstimatedForceObservation, SensorForceObservation


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--preset", default="effort-aware")
    args = ap.parse_args(argv)
    cfg = EstimatorConfig.preset(args.preset)
    variants = {
        "bare SuralpWalk-v0": lambda: suralp_env.SuralpWalkEnv(),
        "SensorForceObservation": lambda: SensorForceObservation(suralp_env.SuralpWalkEnv()),
        f"Estimated ({args.preset}, compiled core)": lambda: EstimatedForceObservation(
            suralp_env.SuralpWalkEnv(), dataclasses.replace(cfg, core="compiled")
        ),
        f"Estimated ({args.preset}, python, daqp)": lambda: EstimatedForceObservation(
            suralp_env.SuralpWalkEnv(), dataclasses.replace(cfg, core="python")
        ),
        f"Estimated ({args.preset}, python, osqp)": lambda: EstimatedForceObservation(
            suralp_env.SuralpWalkEnv(), dataclasses.replace(cfg, solver="osqp", core="python")
        ),
    }
    try:  # the compiled core may refuse the configuration: say why and time the rest
        variants[f"Estimated ({args.preset}, compiled core)"]()
    except ConfigError as err:
        print(f"compiled core not timed: {err}")
        del variants[f"Estimated ({args.preset}, compiled core)"]
    best = dict.fromkeys(variants, 0.0)
    for _ in range(args.repeats):
        for name, make in variants.items():
            best[name] = max(best[name], steps_per_second(make(), args.steps))
    bare = best["bare SuralpWalk-v0"]
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
    print(f"{'env':48s} {'steps/s':>8s} {'ratio':>6s}")
    for name, sps in best.items():
        print(f"{name:48s} {sps:8.0f} {sps / bare:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
