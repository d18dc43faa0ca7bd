"""Privileged probes of the residual task: does knowing the state buy a better recovery?

    python -m training.tools.rl_probe --episodes 60 --workers 2 \
        --probe step-cp=-0.3,0.3,1 --probe step-velocity=-0.5,0.5,1 \
        --probe ankle-cp=-1,1 --out docs/results/rl/probes.json

Each probe (`training.probes.StateProbe`: controller (b) plus a linear rule on the
simulator's true capture-point error) and (b) itself run the same pushed
selection episodes (seeds 1000000 onwards: the seeds (b)'s gains were chosen on,
never the test seeds), and each probe is paired with (b) episode by episode
(fall rates with Wilson intervals, the paired difference with its 95% interval
and the exact McNemar p-value). A probe reads simulator truth: it diagnoses the
action space, it is not an arm of the experiment.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import time
from pathlib import Path

from suralp_env.cli import command_line, positive_int
from training.experiment import ARM, PRESETS, SELECT_SEED, git_commit, make_arm_env, run_episode
from training.hip import TrunkTiltTask
from training.probes import PROBES, StateProbe
from training.rl_train import base_params
from training.stats import paired, wilson
from training.timing import StepTimingTask
from training.tools._cli import fail, parser


def _falls(job: tuple) -> tuple[str, float, list[bool], float]:
    """Worker: the falls of one probe (rule None: (b) itself) on the seeds."""
    rule, gain, seeds, preset = job
    t0 = time.time()
    params = base_params()
    env, ctrl = make_arm_env(ARM["imu-ankle"], PRESETS[preset], params)
    if rule == "timing-side":
        env = StepTimingTask(env)
    elif rule == "trunk-cp":
        env = TrunkTiltTask(env)
    if rule is not None:
        ctrl = StateProbe(env, rule, gain, kp=params["kp"], kd_s=params["kd_s"])
    falls = [run_episode(env, ctrl, s)["fell"] for s in seeds]
    env.close()
    return rule or "imu-ankle", gain, falls, time.time() - t0


def parse_probe(text: str) -> tuple[str, list[float]]:
    """``"step-cp=-0.3,1"`` -> ``("step-cp", [-0.3, 1.0])``; ValueError naming what is wrong."""
    rule, sep, gains = text.partition("=")
    if not sep or rule not in PROBES:
        raise ValueError(f"--probe must be RULE=G1,G2,... with RULE one of {PROBES}, got {text!r}")
    try:
        values = [float(g) for g in gains.split(",") if g.strip()]
    except ValueError:
        raise ValueError(f"--probe {text!r}: gains must be numbers") from None
    if not values:
        raise ValueError(f"--probe {text!r} names no gain")
    return rule, values


def run_probes(
    probes: list[tuple[str, list[float]]], episodes: int, workers: int, preset: str = "full"
) -> dict:
    """(b) and every probe on the first ``episodes`` selection seeds; the paired document."""
    seeds = list(range(SELECT_SEED, SELECT_SEED + episodes))
    jobs = [(None, 0.0, seeds, preset)] + [(r, g, seeds, preset) for r, gs in probes for g in gs]
    with mp.get_context("fork").Pool(min(workers, len(jobs))) as pool:
        results = pool.map(_falls, jobs, chunksize=1)
    _, _, base, _ = results[0]
    rows = []
    for rule, gain, falls, wall in results:
        lo, hi = wilson(sum(falls), len(falls))
        row = {"rule": rule, "gain": gain, "falls": int(sum(falls)), "episodes": len(falls),
               "fall_rate": sum(falls) / len(falls), "ci95": [lo, hi], "wall_s": wall,
               "fell": [int(f) for f in falls]}  # fmt: skip
        if rule != "imu-ankle":
            row["vs_imu_ankle"] = paired(falls, base)
        rows.append(row)
    return {"seeds": [seeds[0], seeds[-1]], "base_params": base_params(), "rows": rows}


def markdown(doc: dict) -> str:
    """The probes as a table: fall rate, and the paired difference against (b)."""
    lines = [
        "| probe | gain | falls | fall rate % [95% Wilson] | vs (b), points [95% CI] | McNemar p |",
        "|---|---|---|---|---|---|",
    ]
    for r in doc["rows"]:
        rate = f"{100 * r['fall_rate']:.1f} [{100 * r['ci95'][0]:.1f}, {100 * r['ci95'][1]:.1f}]"
        if "vs_imu_ankle" in r:
            v = r["vs_imu_ankle"]
            diff = f"{v['diff_points']:+.1f} [{v['ci95'][0]:+.1f}, {v['ci95'][1]:+.1f}]"
            p = f"{v['p']:.2g}"
        else:
            diff, p = "-", "-"
        gain = "-" if r["rule"] == "imu-ankle" else f"{r['gain']:g}"
        lines.append(
            f"| {r['rule']} | {gain} | {r['falls']}/{r['episodes']} | {rate} | {diff} | {p} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.rl_probe", __doc__)
    ap.add_argument("--probe", action="append", default=[], metavar="RULE=G1,G2",
                    help=f"a rule ({', '.join(PROBES)}) and its gains; repeatable")  # fmt: skip
    ap.add_argument("--episodes", type=positive_int, default=60,
                    help="selection episodes per probe (default: %(default)s)")  # fmt: skip
    ap.add_argument("--workers", type=positive_int, default=2,
                    help="worker processes (default: %(default)s)")  # fmt: skip
    ap.add_argument("--preset", choices=sorted(PRESETS), default="full",
                    help="feedback-experiment episode preset (default: %(default)s)")  # fmt: skip
    ap.add_argument("--out", type=Path, help="write the document (JSON) here")
    args = ap.parse_args(argv)
    try:
        probes = [parse_probe(p) for p in args.probe]
    except ValueError as exc:
        fail(ap, exc)
    if not probes:
        fail(ap, "name at least one --probe")
    t0 = time.time()
    doc = run_probes(probes, args.episodes, args.workers, args.preset)
    doc.update(command=command_line("training.tools.rl_probe", argv), commit=git_commit(),
               wall_s=time.time() - t0)  # fmt: skip
    print(markdown(doc))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
