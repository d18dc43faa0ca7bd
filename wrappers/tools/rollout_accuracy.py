"""The estimator's accuracy inside rollouts, over seeded episodes.

    python -m wrappers.tools.rollout_accuracy --episodes 10 --preset paper --pushes 250 500 \
        --payload 0 10 --friction 0.7 1.0 [--known-payload]

Runs the estimated-force env (`SuralpWalkEstimatedForces-v0` with
`EstimationAccuracy`) for episodes seeded 0..N-1 with the given randomisation,
driven by the scripted walker (zero action; `evaluate` takes any obs -> action
callable), and
prints one row per episode and the mean +- std of every `ACCURACY_KEYS` figure.
``--json`` writes the rows.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import wrappers
from suralp_env.cli import parser, positive_int, user_errors
from wrappers.accuracy import ACCURACY_KEYS


def evaluate(
    episodes: int,
    preset: str = "paper",
    policy=None,
    seed0: int = 0,
    **env_kwargs,
) -> list[dict[str, float]]:
    """Run ``episodes`` seeded episodes; return each episode's final accuracy figures.

    Args:
        policy: callable obs -> action, or None for zero action.
        **env_kwargs: SuralpWalk-v0 keyword arguments (pushes, payload, friction...).
    """
    rows = []
    for ep in tqdm(range(episodes), desc="episodes", unit="ep"):
        env = gym.make(wrappers.FEEDBACK_IDS["estimated"], estimator_config=preset, **env_kwargs)
        obs, _ = env.reset(seed=seed0 + ep)
        steps = 0
        while True:
            action = np.zeros(12, dtype=np.float32) if policy is None else policy(obs)
            obs, _, term, trunc, info = env.step(action)
            steps += 1
            if term or trunc:
                break
        row = {k: float(info[k]) for k in ACCURACY_KEYS if k in info}
        row.update(seed=seed0 + ep, steps=steps, fell=bool(info.get("fell", False)))
        rows.append(row)
        env.close()
    return rows


def format_table(rows: list[dict]) -> str:
    keys = ["seed", "steps", "fell", *[k for k in ACCURACY_KEYS if k in rows[0]]]
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append(
            "| "
            + " | ".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys)
            + " |"
        )
    stats = []
    for k in keys:
        vals = np.array([float(r[k]) for r in rows])
        stats.append(f"{vals.mean():.4g} +- {vals.std():.2g}" if k not in ("seed",) else "mean")
    lines.append("| " + " | ".join(stats) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = parser("wrappers.tools.rollout_accuracy", __doc__)
    ap.add_argument("--episodes", type=positive_int, default=5, help="seeded episodes")
    ap.add_argument("--preset", default="paper", help="estimator preset")
    ap.add_argument("--seed", type=int, default=0, help="first episode seed")
    ap.add_argument(
        "--pushes",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="push magnitude range, N (one push every 2-4 s)",
    )
    ap.add_argument(
        "--payload",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="payload mass range on the trunk, kg",
    )
    ap.add_argument(
        "--friction",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="friction coefficient range",
    )
    ap.add_argument("--noisy-sensors", action="store_true", help="SensorNoise.realistic()")
    ap.add_argument(
        "--known-payload",
        action="store_true",
        help="the estimator is given each episode's payload (default: nominal)",
    )
    ap.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        help="episode length cap, env steps of 10 ms",
    )
    ap.add_argument("--json", default=None, help="write the rows to this file")
    args = ap.parse_args(argv)
    import suralp_env

    kw = {}
    if args.pushes:
        kw["push_force_range_n"] = tuple(args.pushes)
    if args.payload:
        kw["payload_mass_range_kg"] = tuple(args.payload)
    if args.friction:
        kw["friction_range"] = tuple(args.friction)
    if args.noisy_sensors:
        kw["sensor_noise"] = suralp_env.SensorNoise.realistic()
    if args.max_steps:
        kw["max_episode_steps"] = args.max_steps
    if args.known_payload:
        kw["estimator_knows_payload"] = True
    with user_errors(ap):  # the settings, checked by building the env once
        gym.make(wrappers.FEEDBACK_IDS["estimated"], estimator_config=args.preset, **kw).close()
    rows = evaluate(args.episodes, args.preset, None, args.seed, **kw)
    print(format_table(rows))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
