"""Does exploration knock the walker over? The initial policy before any training.

    python -m training.tools.rl_explore [--episodes 30] [--pushed-episodes 60] \
        [--log-std -2.5 -1.6] [--out FILE.json] [key=value ...]

The initial residual policy (`training.asymmetric`: zero mean, so deterministic it
is exactly controller (b)) sampled as PPO samples it in training (Gaussian
residual noise of std exp(log_std_init) per action unit), on unpushed walks
(seeds 3000000 onwards: neither training, selection nor test seeds) and on the
pushed selection episodes (1000000 onwards), beside controller (b) alone
(the same policy, deterministic) on the same episodes; every fall counted.
Config overrides (``key=value``, as `training.tools.rl_run` takes them) change the
task, e.g. ``task.trunk_tilt_scale_rad=0.15`` explores the action with the hip strategy;
the check's own settings are laid over them (``n_envs``, ``task.pushes_per_episode``,
``hyperparams.log_std_init``, and (b)'s ``task.attitude_kp``).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from training.experiment import SELECT_SEED, git_commit
from training.rl_train import base_params, build_model, make_training_venv, residual_config
from training.stats import paired, wilson
from training.tools._cli import parser

UNPUSHED_SEED = 3_000_000


def episode_falls(
    log_std: float,
    pushes: int,
    seeds: list[int],
    deterministic: bool,
    feedback: str = "none",
    overrides: list[str] | None = None,
) -> list[bool]:
    """Falls of the initial policy (log std ``log_std``) on the seeded episodes, the
    pilot's config with ``overrides`` (``key=value``) laid over it."""
    import torch

    base = base_params()
    cfg = residual_config(
        "pilot",
        [
            *(overrides or []),
            "n_envs=1",
            f"task.pushes_per_episode={pushes}",
            f"hyperparams.log_std_init={log_std}",
        ],
        attitude_kp=base["attitude_kp"],
    )
    venv = make_training_venv(feedback, cfg, base)
    model = build_model(cfg, venv, seed=0)
    torch.manual_seed(0)
    falls = []
    for s in seeds:
        venv.seed(s)
        obs = venv.reset()
        while True:
            act, _ = model.predict(obs, deterministic=deterministic)
            obs, _, done, info = venv.step(act)
            if done[0]:
                falls.append(bool(info[0].get("fell")) or bool(info[0].get("diverged")))
                break
    venv.close()
    return falls


def _row(name: str, falls: list[bool]) -> dict:
    lo, hi = wilson(int(sum(falls)), len(falls))
    return {
        "what": name,
        "episodes": len(falls),
        "falls": int(sum(falls)),
        "fall_rate": float(np.mean(falls)),
        "ci95": [lo, hi],
        "fell": falls,
    }


def main(argv: list[str] | None = None) -> int:
    ap = parser("training.tools.rl_explore", __doc__)
    ap.add_argument("--episodes", type=int, default=30, help="unpushed walks per policy")
    ap.add_argument("--pushed-episodes", type=int, default=60, help="pushed walks per policy")
    ap.add_argument(
        "--log-std",
        type=float,
        nargs="+",
        default=[-2.5],
        help="initial log std(s); the pushed walks use the first",
    )
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="config keys (rl_run)")
    args = ap.parse_args(argv)
    over = list(args.overrides)
    t0 = time.time()
    quiet = list(range(UNPUSHED_SEED, UNPUSHED_SEED + args.episodes))
    pushed = list(range(SELECT_SEED, SELECT_SEED + args.pushed_episodes))
    rows: list[dict] = []

    def add(row: dict) -> None:  # printed as it comes: the whole check takes a while
        rows.append(row)
        extra = ""
        if "vs_b" in row:
            v = row["vs_b"]
            extra = f"; vs (b) {v['diff_points']:+.1f} points, McNemar p {v['p']:.2g}"
        lo, hi = row["ci95"]
        print(
            f"{row['what']}: {row['falls']}/{row['episodes']} falls "
            f"({100 * row['fall_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]){extra} "
            f"({time.time() - t0:.0f} s)",
            flush=True,
        )

    add(_row("controller (b), unpushed", episode_falls(-2.5, 0, quiet, True, overrides=over)))
    for ls in args.log_std:
        falls = episode_falls(ls, 0, quiet, False, overrides=over)
        add(_row(f"initial policy, log_std {ls:g}, unpushed", falls))
    if args.pushed_episodes:
        b = episode_falls(-2.5, 1, pushed, True, overrides=over)
        add(_row("controller (b), pushed", b))
        ls = args.log_std[0]  # the first: the training setting
        r = episode_falls(ls, 1, pushed, False, overrides=over)
        add({**_row(f"initial policy, log_std {ls:g}, pushed", r), "vs_b": paired(r, b)})
    print(f"wall {time.time() - t0:.0f} s")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            json.dump(
                {
                    "command": "python -m training.tools.rl_explore "
                    + " ".join(sys.argv[1:] if argv is None else argv),
                    "rows": rows,
                    "commit": git_commit(),
                    "wall_s": time.time() - t0,
                },
                f,
                indent=1,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
