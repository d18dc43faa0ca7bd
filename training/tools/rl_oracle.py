"""The hindsight oracle on the residual task (`training.oracle`): what the action can reach.

    python -m training.tools.rl_oracle --seeds test --episodes 200 --workers 2 \
        --out docs/results/rl/oracle.json

Controller (b) runs every episode. ``--action timing`` searches the task's action with
step timing added (`training.timing.StepTimingTask`: a fifth component, the gait
clock's rate). On each one it falls on, the cross-entropy
search looks for a residual sequence (piecewise constant after the push's onset)
with which the robot does not fall, rolling every candidate out from a snapshot
at the onset (so it knows the push and the sensor noise to come); each rescue
found is then re-rolled with small Gaussian noise added (``--robust-std``) to see
whether it is a basin a policy could find or a needle. On the first
``--harm-episodes`` episodes (b) survives, random residual sequences at each
``--harm-std`` say how often such perturbations make a walk fall.

Summary: (b)'s falls, the oracle's (every rescue counted) and the robust oracle's
(rescues that survive at least half of the noisy re-rolls), each with a Wilson
interval and paired with (b) (exact McNemar). The oracle is an upper bound on the
residual policies, not an arm: it reads the future.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from suralp_env.cli import command_line, positive_int
from training.experiment import (
    ARM,
    PRESETS,
    SELECT_SEED,
    TEST_SEED,
    git_commit,
    make_arm_env,
    run_episode,
)
from training.oracle import (
    PaddedController,
    ResidualSequence,
    ablations,
    cem_rescue,
    snapshot_at_push,
    survival_under_noise,
)
from training.rl_train import base_params
from training.stats import paired, wilson
from training.timing import StepTimingTask
from training.tools._cli import fail, parser

_ENV: dict = {}


ACTIONS = ("footstep-ankle", "timing")
"""The action families searched: the residual policies' own, or it with step timing."""


def _arm(preset: str, action: str):
    if (preset, action) not in _ENV:
        env, ctrl = make_arm_env(ARM["imu-ankle"], PRESETS[preset], base_params())
        if action == "timing":  # (b) acts on the task's slices and leaves the clock alone
            env, ctrl = StepTimingTask(env), PaddedController(ctrl, 5)
        _ENV[preset, action] = env, ctrl
    return _ENV[preset, action]


def episode_job(job: dict) -> dict:
    """Worker: (b) on one seed; the search if it fell, the harm draws if asked and it did not."""
    env, ctrl = _arm(job["preset"], job["action"])
    seq = ResidualSequence(job["segments"], job["segment_s"], 5 if job["action"] == "timing" else 4)
    seed = job["seed"]
    rng = np.random.default_rng([seed, 7])
    t0 = time.time()
    base = run_episode(env, ctrl, seed)
    row = {"seed": seed, "fell": base["fell"], "fall_time_s": base["fall_time_s"],
           "push_start_s": base["push_start_s"], "push_force_n": base["push_force_n"]}  # fmt: skip
    if base["fell"] or job["harm"]:
        snap = snapshot_at_push(env, ctrl, seed)
    if base["fell"]:
        if snap is None:  # fell before its push: nothing a residual from the push can change
            row["search"] = {"rescued": False, "rollouts": 0, "before_push": True}
        else:
            found = cem_rescue(snap, ctrl, seq, rng, **job["cem"])
            if found["rescued"]:
                found["robust_alive"] = survival_under_noise(
                    snap, ctrl, seq, found["residual"], job["robust_std"], job["robust_draws"], rng
                )
                if job["ablate"]:
                    found["ablations"] = ablations(snap, ctrl, seq, np.array(found["residual"]))
                found["push_frame_mean"] = push_frame_mean(found["residual"], row["push_force_n"])
            row["search"] = found
    elif job["harm"] and snap is not None:
        row["harm"] = {
            str(s): job["harm_draws"]
            - survival_under_noise(snap, ctrl, seq, np.zeros(seq.shape), s, job["harm_draws"], rng)
            for s in job["harm_std"]
        }
    row["wall_s"] = time.time() - t0
    return row


def push_frame_mean(residual: list, push_force_n: list) -> list[float]:
    """The residual's mean over its first two windows in the push's frame: + is a footstep
    along the push (x, y), and an ankle offset the way (b) answers a lean along the push
    (+pitch for +x, -roll for +y: `training.controllers`); a clock rate as it is."""
    sx = 1.0 if push_force_n[0] >= 0 else -1.0
    sy = 1.0 if push_force_n[1] >= 0 else -1.0
    r = np.asarray(residual)[:2].mean(axis=0)
    return (r * np.array([sx, sy, sx, -sy, 1.0])[: r.size]).tolist()


def summarise(rows: list[dict], robust_draws: int, harm_draws: int) -> dict:
    """Fall rates of (b), the oracle and the robust oracle, paired; the harm of noise."""
    base = [r["fell"] for r in rows]
    search = [r.get("search", {}) for r in rows]
    oracle = [f and not s.get("rescued", False) for f, s in zip(base, search, strict=True)]
    robust = [
        f and not (s.get("rescued", False) and 2 * s["robust_alive"] >= robust_draws)
        for f, s in zip(base, search, strict=True)
    ]
    n = len(rows)

    def rate(falls: list[bool]) -> dict:
        k = int(sum(falls))
        return {"falls": k, "episodes": n, "fall_rate": k / n, "ci95": list(wilson(k, n))}

    out = {"imu-ankle": rate(base), "oracle": rate(oracle), "robust-oracle": rate(robust)}
    out["oracle"]["vs_imu_ankle"] = paired(oracle, base)
    out["robust-oracle"]["vs_imu_ankle"] = paired(robust, base)
    out["rescued"] = int(sum(s.get("rescued", False) for s in search))
    out["rollouts"] = int(sum(s.get("rollouts", 0) for s in search))
    harm: dict[str, list[int]] = {}
    for r in rows:
        for std, falls in r.get("harm", {}).items():
            harm.setdefault(std, []).append(falls)
    out["harm"] = {
        std: {
            "episodes": len(v),
            "draws": len(v) * harm_draws,
            "falls": int(sum(v)),
            "fall_rate": sum(v) / (len(v) * harm_draws),
            "ci95": list(wilson(int(sum(v)), len(v) * harm_draws)),
        }  # fmt: skip
        for std, v in sorted(harm.items(), key=lambda kv: float(kv[0]))
    }
    robust_rows = [s for s in search if s.get("rescued") and 2 * s["robust_alive"] >= robust_draws]
    abl = [s["ablations"] for s in robust_rows if "ablations" in s]
    if abl:
        out["ablations"] = {"rescues": len(abl), **{k: int(sum(a[k] for a in abl)) for k in abl[0]}}
    if robust_rows:
        m = np.array([s["push_frame_mean"] for s in robust_rows])
        out["push_frame"] = {"rescues": len(m), "mean": m.mean(axis=0).tolist(),
                             "positive_share": (m > 0).mean(axis=0).tolist()}  # fmt: skip
    return out


def markdown(summary: dict) -> str:
    """The summary as two tables: fall rates, and falls caused by random residuals."""
    lines = ["| policy | falls | fall rate % [95% Wilson] | vs (b), points [95% CI] | McNemar p |",
             "|---|---|---|---|---|"]  # fmt: skip
    for name in ("imu-ankle", "oracle", "robust-oracle"):
        s = summary[name]
        rate = f"{100 * s['fall_rate']:.1f} [{100 * s['ci95'][0]:.1f}, {100 * s['ci95'][1]:.1f}]"
        diff, p = "-", "-"
        if "vs_imu_ankle" in s:
            v = s["vs_imu_ankle"]
            diff = f"{v['diff_points']:+.1f} [{v['ci95'][0]:+.1f}, {v['ci95'][1]:+.1f}]"
            p = f"{v['p']:.2g}"
        lines.append(f"| {name} | {s['falls']}/{s['episodes']} | {rate} | {diff} | {p} |")
    if summary["harm"]:
        lines += [
            "",
            "| random residual std | walks (b) survives | draws | falls | % [95% Wilson] |",
            "|---|---|---|---|---|",
        ]
        for std, h in summary["harm"].items():
            lines.append(
                f"| {std} | {h['episodes']} | {h['draws']} | {h['falls']} | "
                f"{100 * h['fall_rate']:.1f} [{100 * h['ci95'][0]:.1f}, {100 * h['ci95'][1]:.1f}] |"
            )
    if "ablations" in summary:
        a = dict(summary["ablations"])
        n = a.pop("rescues")
        lines += ["", f"Robust rescues that survive each ablation (of {n}):", ""]
        lines += ["| ablation | rescues |", "|---|---|"]
        lines += [f"| {k} | {v}/{n} |" for k, v in a.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.rl_oracle", __doc__)
    ap.add_argument("--seeds", choices=("test", "select"), default="test",
                    help="test seeds (2000000 on) or selection seeds (1000000 on)")  # fmt: skip
    ap.add_argument("--episodes", type=positive_int, default=200)
    ap.add_argument("--workers", type=positive_int, default=2)
    ap.add_argument("--preset", choices=sorted(PRESETS), default="full")
    ap.add_argument("--action", choices=ACTIONS, default="footstep-ankle",
                    help="the action searched (timing: with StepTimingTask's clock)")  # fmt: skip
    ap.add_argument("--segments", type=positive_int, default=10)
    ap.add_argument("--segment-s", type=float, default=0.2)
    ap.add_argument("--population", type=positive_int, default=24)
    ap.add_argument("--elites", type=positive_int, default=6)
    ap.add_argument("--iterations", type=positive_int, default=8)
    ap.add_argument("--std0", type=float, default=0.5, help="the search's initial std")
    ap.add_argument("--robust-std", type=float, default=0.1)
    ap.add_argument("--robust-draws", type=positive_int, default=10)
    ap.add_argument("--harm-episodes", type=int, default=20,
                    help="non-falling episodes that get random residuals (0: none)")  # fmt: skip
    ap.add_argument("--harm-std", default="0.05,0.1,0.2,0.5")
    ap.add_argument("--harm-draws", type=positive_int, default=6)
    ap.add_argument("--ablate", action="store_true",
                    help="re-roll each rescue with parts of it zeroed")  # fmt: skip
    ap.add_argument("--out", type=Path, help="write the document (JSON) here")
    args = ap.parse_args(argv)
    try:
        harm_std = [float(s) for s in args.harm_std.split(",") if s.strip()]
        ResidualSequence(args.segments, args.segment_s)
        if not (args.std0 > 0 and args.robust_std >= 0 and all(s > 0 for s in harm_std)):
            raise ValueError("--std0 and every --harm-std must be > 0, --robust-std >= 0")
        if args.elites > args.population:
            raise ValueError(f"--elites {args.elites} > --population {args.population}")
    except ValueError as exc:
        fail(ap, exc)
    first = TEST_SEED if args.seeds == "test" else SELECT_SEED
    seeds = list(range(first, first + args.episodes))
    t0 = time.time()
    common = {"preset": args.preset, "action": args.action,
              "segments": args.segments, "segment_s": args.segment_s,
              "cem": {"population": args.population, "elites": args.elites,
                      "iterations": args.iterations, "std0": args.std0},
              "robust_std": args.robust_std, "robust_draws": args.robust_draws,
              "harm_std": harm_std, "harm_draws": args.harm_draws,
              "ablate": args.ablate}  # fmt: skip
    # the harm draws go to the first --harm-episodes seeds (b) survives: decided as rows come
    # back would make the set depend on timing, so the first 2 x --harm-episodes seeds are asked
    # and the rows past the quota dropped
    jobs = [dict(common, seed=s, harm=i < 2 * args.harm_episodes) for i, s in enumerate(seeds)]
    with mp.get_context("fork").Pool(min(args.workers, len(jobs))) as pool:
        rows = []
        for row in pool.imap(episode_job, jobs, chunksize=1):
            rows.append(row)
            s = row.get("search")
            found = "" if s is None else f"rescued={s['rescued']} rollouts={s['rollouts']}"
            if s is not None and "robust_alive" in s:
                found += f" robust={s['robust_alive']}/{args.robust_draws}"
            fell = "fell" if row["fell"] else "-"
            print(row["seed"], fell, found, f"{row['wall_s']:.0f}s", flush=True)
    kept = 0
    for row in rows:
        if "harm" in row:
            kept += 1
            if kept > args.harm_episodes:
                del row["harm"]
    doc = {"seeds": [seeds[0], seeds[-1]], "base_params": base_params(), **common,
           "summary": summarise(rows, args.robust_draws, args.harm_draws), "episodes": rows,
           "command": command_line("training.tools.rl_oracle", argv), "commit": git_commit(),
           "wall_s": time.time() - t0}  # fmt: skip
    print(markdown(doc["summary"]))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
