"""The hindsight oracle on the residual task (`training.oracle`): what the action can reach.

    python -m training.tools.rl_oracle --seeds test --episodes 200 --workers 2 \
        --out docs/results/rl/oracle.json

Controller (b) runs every episode. ``--action timing`` searches the task's action with
step timing added (`training.timing.StepTimingTask`: a fifth component, the gait
clock's rate), ``--action hip`` with the hip strategy added (`training.hip.TrunkTiltTask`:
the trunk's commanded pitch and roll, (b) fed the legs' frame by `TiltCompensated`).
On each one it falls on, the cross-entropy search looks for a residual sequence
(piecewise constant after the push's onset) with which the robot does not fall,
rolling every candidate out from a snapshot at the onset (so it knows the push and
the sensor noise to come); each rescue found is then re-rolled with small Gaussian
noise added (``--robust-std``) to see whether it is a basin a policy could find or a
needle. On the first ``--harm-episodes`` episodes (b) survives, random residual sequences at each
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
from training.controllers import _task
from training.experiment import (
    ARM,
    PRESETS,
    SELECT_SEED,
    TEST_SEED,
    git_commit,
    make_arm_env,
    run_episode,
)
from training.hip import TiltCompensated, TrunkTiltTask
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


ACTIONS = {"footstep-ankle": 4, "timing": 5, "hip": 6}
"""The action families searched and their sizes: the residual policies' own, it with step
timing, or it with the trunk's tilt."""


def _arm(preset: str, action: str):
    if (preset, action) not in _ENV:
        env, ctrl = make_arm_env(ARM["imu-ankle"], PRESETS[preset], base_params())
        if action == "timing":  # (b) acts on the task's slices and leaves the clock alone
            env, ctrl = StepTimingTask(env), PaddedController(ctrl, 5)
        elif action == "hip":  # (b) on the legs' frame, the trunk's tilt left at 0
            env = TrunkTiltTask(env)
            ctrl = TiltCompensated(ctrl, env)
        _ENV[preset, action] = env, ctrl
    return _ENV[preset, action]


def _swing_at(env, t_s: float) -> int:
    """The foot swinging at plan time ``t_s`` (0 right, 1 left, -1 double support)."""
    return _task(env).swing_foot(env.unwrapped.plan.index(t_s))


def episode_job(job: dict) -> dict:
    """Worker: (b) on one seed; the search if it fell, the harm draws if asked and it did not."""
    env, ctrl = _arm(job["preset"], job["action"])
    seq = ResidualSequence(job["segments"], job["segment_s"], ACTIONS[job["action"]])
    seed = job["seed"]
    rng = np.random.default_rng([seed, 7])
    t0 = time.time()
    base = run_episode(env, ctrl, seed)
    row = {"seed": seed, "fell": base["fell"], "fall_time_s": base["fall_time_s"],
           "push_start_s": base["push_start_s"], "push_force_n": base["push_force_n"]}  # fmt: skip
    snap = None
    if base["fell"] or job["harm"]:
        snap = snapshot_at_push(env, ctrl, seed)
    if snap is not None:
        row["swing_at_push"] = _swing_at(env, snap.push_start_s)
    if base["fell"]:
        if snap is None:  # no push, or a fall before it: nothing a residual from it can change
            row["search"] = {"rescued": False, "rollouts": 0, "no_snapshot": True}
        else:
            found = cem_rescue(snap, ctrl, seq, rng, **job["cem"])
            if found["rescued"]:
                found["robust_alive"] = survival_under_noise(
                    snap, ctrl, seq, found["residual"], job["robust_std"], job["robust_draws"], rng
                )
                if job["ablate"]:
                    found["ablations"] = ablations(snap, ctrl, seq, np.array(found["residual"]))
            row["search"] = found
    elif job["harm"] and snap is not None:
        row["harm"] = {
            str(s): job["harm_draws"]
            - survival_under_noise(snap, ctrl, seq, np.zeros(seq.shape), s, job["harm_draws"], rng)
            for s in job["harm_std"]
        }
    row["wall_s"] = time.time() - t0
    return row


def ablate_job(job: dict) -> dict:
    """Worker: the ablations of one stored rescue (``--ablate-from``), without a new search."""
    env, ctrl = _arm(job["preset"], job["action"])
    seq = ResidualSequence(job["segments"], job["segment_s"], ACTIONS[job["action"]])
    snap = snapshot_at_push(env, ctrl, job["seed"])
    if snap is None:
        raise ValueError(f"seed {job['seed']}: no push to start the stored rescue from")
    return {
        "seed": job["seed"],
        "swing_at_push": _swing_at(env, snap.push_start_s),
        "ablations": ablations(snap, ctrl, seq, np.array(job["residual"])),
    }


def push_frame(residual: list, push_force_n: list, swing: int | None) -> list[float]:
    """A residual's mean over its first two windows (0.4 s), turned into the push's frame.

    Args:
        residual: (windows, 4, 5 or 6) task units.
        push_force_n: (3,) the push, world frame [N].
        swing: the foot swinging at the push (0 right, 1 left, -1 or None: none).

    Returns:
        [footstep along the push, footstep across it (+90 deg), ankle along (the
        (pitch, -roll) offset (b) gives a lean: + is (b)'s answer to this push), ankle
        across] and, with 5 components, the clock rate times s sign(f_y) (s = +1 while
        the left foot swings, -1 the right, 0 in double support: + hurries a step
        toward which the push points); with 6, the trunk's lean (pitch, -roll) along
        the push and across it (+: leaning the trunk the way the push goes).
    """
    r = np.asarray(residual, dtype=np.float64)[:2].mean(axis=0)
    f = np.asarray(push_force_n[:2], dtype=np.float64)
    u = f / max(float(np.linalg.norm(f)), 1e-9)
    across = np.array([-u[1], u[0]])
    step, ankle = r[0:2], np.array([r[2], -r[3]])
    out = [float(step @ u), float(step @ across), float(ankle @ u), float(ankle @ across)]
    if r.size == 5:
        side = 0.0 if swing is None or swing < 0 else (1.0 if swing == 1 else -1.0)
        out.append(float(r[4] * side * np.sign(f[1])))
    if r.size == 6:
        lean = np.array([r[4], -r[5]])
        out += [float(lean @ u), float(lean @ across)]
    return out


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
    rescued = [r for r in rows if r.get("search", {}).get("rescued")]
    robust_rows = [r for r in rescued if 2 * r["search"]["robust_alive"] >= robust_draws]
    abl = [r["search"]["ablations"] for r in robust_rows if "ablations" in r["search"]]
    if abl:
        out["ablations"] = {"rescues": len(abl), **{k: int(sum(a[k] for a in abl)) for k in abl[0]}}
    if robust_rows:
        m = np.array([
            push_frame(r["search"]["residual"], r["push_force_n"], r.get("swing_at_push"))
            for r in robust_rows
        ])  # fmt: skip
        out["push_frame"] = {"rescues": len(m), "mean": m.mean(axis=0).tolist(),
                             "positive": (m > 0).sum(axis=0).tolist()}  # fmt: skip
    if rescued:  # the rescues' survival under the robustness noise, summed: walks expected saved
        out["rescues_alive_under_noise"] = float(
            sum(r["search"]["robust_alive"] for r in rescued) / robust_draws
        )

    def after_push(rs: list[dict]) -> list[float]:
        return sorted(round(r["fall_time_s"] - r["push_start_s"], 3) for r in rs)

    fell = [r for r in rows if r["fell"] and "no_snapshot" not in r.get("search", {})]
    out["fall_after_push_s"] = {
        "rescued": after_push([r for r in fell if r["search"].get("rescued")]),
        "not_rescued": after_push([r for r in fell if not r["search"].get("rescued")]),
    }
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
    if "push_frame" in summary:
        pf = summary["push_frame"]
        names = ["step along", "step across", "ankle along", "ankle across"]
        names += ["clock toward"] if len(pf["mean"]) == 5 else ["trunk along", "trunk across"]
        parts = [
            f"{name} {m:+.2f} ({k}/{pf['rescues']} > 0)"
            for name, m, k in zip(names, pf["mean"], pf["positive"], strict=False)
        ]
        lines += ["", "Robust rescues' first 0.4 s in the push's frame: " + ", ".join(parts)]
    return "\n".join(lines)


def ablate_from(path: Path, workers: int, argv: list[str] | None) -> dict:
    """A stored oracle document with every robust or fragile rescue ablated again (the
    current `training.oracle.ablations`, negated and reversed among them), re-summarised."""
    doc = json.loads(path.read_text())
    rows = doc["episodes"]
    jobs = [
        {
            "preset": doc["preset"],
            "action": doc.get("action", "footstep-ankle"),
            "segments": doc["segments"],
            "segment_s": doc["segment_s"],
            "seed": r["seed"],
            "residual": r["search"]["residual"],
        }  # fmt: skip
        for r in rows
        if r.get("search", {}).get("rescued")
    ]
    t0 = time.time()
    with mp.get_context("fork").Pool(max(1, min(workers, len(jobs)))) as pool:
        done = {d["seed"]: d for d in pool.imap(ablate_job, jobs, chunksize=1)}
    for r in rows:
        if r["seed"] in done:
            r["swing_at_push"] = done[r["seed"]]["swing_at_push"]
            r["search"]["ablations"] = done[r["seed"]]["ablations"]
    doc["ablate"] = True
    doc["summary"] = summarise(rows, doc["robust_draws"], doc["harm_draws"])
    doc["ablated"] = {"command": command_line("training.tools.rl_oracle", argv),
                      "commit": git_commit(), "wall_s": time.time() - t0}  # fmt: skip
    return doc


def _publish(doc: dict, out: Path | None) -> None:
    """Print the document's tables; write it as JSON to ``out`` if given."""
    print(markdown(doc["summary"]))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(doc, indent=1))


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.rl_oracle", __doc__)
    ap.add_argument("--seeds", choices=("test", "select"), default="test",
                    help="test seeds (2000000 on) or selection seeds (1000000 on)")  # fmt: skip
    ap.add_argument("--episodes", type=positive_int, default=200)
    ap.add_argument("--workers", type=positive_int, default=2)
    ap.add_argument("--preset", choices=sorted(PRESETS), default="full")
    ap.add_argument("--action", choices=ACTIONS, default="footstep-ankle",
                    help="the action searched (timing: with StepTimingTask's clock; hip: with "
                         "TrunkTiltTask's trunk tilt)")  # fmt: skip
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
    ap.add_argument("--ablate-from", type=Path, metavar="DOC",
                    help="ablate a stored document's rescues again, no new search")  # fmt: skip
    ap.add_argument("--out", type=Path, help="write the document (JSON) here")
    args = ap.parse_args(argv)
    if args.ablate_from is not None:
        if args.out is None:
            fail(ap, "--ablate-from needs --out")
        try:
            doc = ablate_from(args.ablate_from, args.workers, argv)
        except (OSError, KeyError, json.JSONDecodeError) as exc:
            fail(ap, f"--ablate-from {args.ablate_from}: not an oracle document ({exc!r})")
        _publish(doc, args.out)
        return 0
    try:
        if args.harm_episodes < 0:
            raise ValueError(f"--harm-episodes must be >= 0, got {args.harm_episodes}")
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
    _publish(doc, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
