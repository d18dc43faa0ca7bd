"""Distil the hindsight oracle into a policy by behaviour cloning (`training.distil`).

    python -m training.tools.rl_distil collect --first-seed 5000000 --episodes 300 \
        --workers 2 --out OUT/distil-data.npz
    python -m training.tools.rl_distil fit --data OUT/distil-data.npz --out OUT/distil-net.pt
    python -m training.tools.rl_distil test --net OUT/distil-net.pt --episodes 200 \
        --variant none=1 --variant push=1,0.3 --out docs/results/rl/distil-test.json

``collect`` runs controller (b) on each seed (fresh seeds, never the test seeds);
on a walk it falls on, the oracle's cross-entropy search (`training.oracle
.cem_rescue`, its settings as in `training.tools.rl_oracle`) looks for a rescue
from the push's onset; a rescued walk's (observation, residual) pairs over the
sequence's windows are recorded, and so are a surviving walk's with a zero
residual. With ``--teacher smallest`` the label of a rescued walk is not the
search's first survivor but the least-norm rescue `training.oracle.smallest_rescue`
finds by shrinking it (each walk records both labels' rms and both searches'
cost); the teacher is part of the run's settings, so a data set or a resumed run
never mixes teachers. Each walk is written to ``<out>.parts/`` when done: a cut run started
again with the same command goes on where it stopped; the parts are joined into
``<out>`` at the end. ``fit`` fits the MLP, reports the mean squared error on
held-out walks against predicting 0, then fits again on every walk and saves
that net. ``test`` runs (b) and (b) + the net (each ``--variant GATE=SCALES``:
gate ``none`` acts everywhere, ``push`` only within ``--window-s`` of the true
push onset, privileged) on the test seeds, paired with (b) walk by walk, with the
root mean square of the residual each walk received while it acted (task units).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import shutil
import time
from pathlib import Path

import numpy as np

from suralp_env.cli import command_line, positive_int
from training.distil import GATES, DistilledResidual, FittedNet, fit_mlp, record_pairs
from training.distil_data import PairSet, Parts, collect_summary, setting
from training.experiment import ARM, PRESETS, TEST_SEED, git_commit, make_arm_env, run_episode
from training.oracle import ResidualSequence, cem_rescue, rms, smallest_rescue, snapshot_at_push
from training.residual import task_index
from training.rl_train import base_params
from training.stats import paired, wilson
from training.tools._cli import fail, parser

PROG = "training.tools.rl_distil"
TEST_BLOCK = (TEST_SEED, TEST_SEED + 10_000)
"""Seeds a collect run refuses: the test seeds' block (the gate's walks among them)."""
TEACHERS = ("first", "smallest")
"""A rescue's label in a collect run (`collect_job`)."""
PART1 = Path(__file__).resolve().parents[2] / "docs/results/feedback/test_episodes.json"
"""Part 1's test walks: (b)'s falls there are checked against the test run's own."""

_ENV: dict = {}


def _arm(preset: str):
    """(env, controller (b), actor columns) of a preset, cached per worker process."""
    if preset not in _ENV:
        env, ctrl = make_arm_env(ARM["imu-ankle"], PRESETS[preset], base_params())
        common, force = task_index(env)
        _ENV[preset] = env, ctrl, np.concatenate([common, force])
    return _ENV[preset]


def collect_job(job: dict) -> dict:
    """Worker: one walk's record, its pairs written to the part files."""
    env, ctrl, cols = _arm(job["preset"])
    seq = ResidualSequence(job["segments"], job["segment_s"])
    seed = job["seed"]
    t0, c0 = time.time(), time.process_time()
    base = run_episode(env, ctrl, seed)
    row = {"seed": seed, "fell": base["fell"], "fall_time_s": base["fall_time_s"],
           "push_start_s": base["push_start_s"], "push_force_n": base["push_force_n"]}  # fmt: skip
    obs, res = np.zeros((0, cols.size), np.float32), np.zeros((0, 4))
    snap = snapshot_at_push(env, ctrl, seed)
    if snap is None:
        row["no_snapshot"] = True
    elif base["fell"]:
        s0, sc0 = time.time(), time.process_time()
        found = cem_rescue(snap, ctrl, seq, np.random.default_rng([seed, 7]), **job["cem"])
        row["search"] = {"rescued": found["rescued"], "rollouts": found["rollouts"],
                         "cpu_s": time.process_time() - sc0, "wall_s": time.time() - s0,
                         "residual": found["residual"]}  # fmt: skip
        label = np.array(found["residual"])
        if found["rescued"]:
            row["search"]["rms"] = rms(label)
        if found["rescued"] and job["teacher"] == "smallest":
            s0, sc0 = time.time(), time.process_time()
            small = smallest_rescue(snap, ctrl, seq, np.random.default_rng([seed, 11]), label,
                                    **job["shrink"])  # fmt: skip
            row["shrink"] = {**small, "cpu_s": time.process_time() - sc0,
                             "wall_s": time.time() - s0}  # fmt: skip
            label = np.array(small["residual"])
        if found["rescued"]:
            obs, res = record_pairs(snap, ctrl, label, seq, cols)
    else:
        obs, res = record_pairs(snap, ctrl, np.zeros(seq.shape), seq, cols)
    row.update(samples=len(obs), cpu_s=time.process_time() - c0, wall_s=time.time() - t0)
    Parts(Path(job["out"]), job["config"]).write(seed, obs, res, row)
    return row


def collect(args, argv: list[str] | None) -> dict:
    """The collect command: every seed's walk (resuming from its parts), joined."""
    first = args.first_seed
    if first < 0:
        raise ValueError(f"--first-seed must be >= 0, got {first}")
    seeds = list(range(first, first + args.episodes))
    if seeds[0] < TEST_BLOCK[1] and seeds[-1] >= TEST_BLOCK[0]:
        raise ValueError(f"seeds {seeds[0]}-{seeds[-1]} overlap the test seeds' block "
                         f"{TEST_BLOCK[0]}-{TEST_BLOCK[1] - 1}: collect elsewhere")  # fmt: skip
    seq = ResidualSequence(args.segments, args.segment_s)
    if not args.std0 > 0 or args.elites > args.population:
        raise ValueError(f"need --std0 > 0 and --elites <= --population, got {args.std0}, "
                         f"{args.elites}, {args.population}")  # fmt: skip
    config = {"preset": args.preset, "segments": seq.segments, "segment_s": seq.segment_s,
              "cem": {"population": args.population, "elites": args.elites,
                      "iterations": args.iterations, "std0": args.std0},
              "base_params": base_params(), "teacher": args.teacher, "shrink": None}  # fmt: skip
    if args.teacher == "smallest":
        if (
            args.shrink_elites > args.shrink_population
            or not args.shrink_std_rel > 0
            or args.shrink_iterations < 0
        ):
            raise ValueError(f"need --shrink-elites <= --shrink-population, --shrink-std-rel "
                             f"> 0 and --shrink-iterations >= 0, got {args.shrink_elites}, "
                             f"{args.shrink_population}, {args.shrink_std_rel}, "
                             f"{args.shrink_iterations}")  # fmt: skip
        config["shrink"] = {"population": args.shrink_population, "elites": args.shrink_elites,
                            "iterations": args.shrink_iterations,
                            "std_rel": args.shrink_std_rel}  # fmt: skip
    parts = Parts(args.out, config)
    todo = [s for s in seeds if s not in parts.done()]
    print(f"{len(seeds) - len(todo)} of {len(seeds)} walks already collected", flush=True)
    t0 = time.time()
    jobs = [{**config, "config": config, "out": str(args.out), "seed": s} for s in todo]
    if jobs:
        with mp.get_context("fork").Pool(min(args.workers, len(jobs))) as pool:
            for row in pool.imap(collect_job, jobs, chunksize=1):
                s = row.get("search")
                found = "" if s is None else f" rescued={s['rescued']} rollouts={s['rollouts']}"
                if "shrink" in row:
                    k = row["shrink"]
                    found += (f" rms {k['rms_found']:.3f}->{k['rms']:.3f} (alpha {k['alpha']:g}, "
                              f"{k['rollouts']} rollouts)")  # fmt: skip
                print(row["seed"], "fell" if row["fell"] else "-", f"samples={row['samples']}"
                      f"{found} {row['wall_s']:.0f}s", flush=True)  # fmt: skip
    cols = _arm(args.preset)[2]
    meta = {**config, "seeds": [seeds[0], seeds[-1]], "command": command_line(PROG, argv),
            "commit": git_commit(), "wall_s_this_run": time.time() - t0}  # fmt: skip
    data = parts.join(seeds, cols, meta)
    data.meta["summary"] = collect_summary(data.meta["walks"])
    data.save(args.out)
    shutil.rmtree(parts.dir)  # the one file holds everything now
    return {k: v for k, v in data.meta.items() if k != "walks"} | {
        "walks": [{k: v for k, v in r.items() if k != "residual"} for r in data.meta["walks"]]
    }


def mse(pred: np.ndarray, target: np.ndarray) -> float | None:
    """Mean squared error over samples and components (None for no sample)."""
    return float(((pred - target) ** 2).mean()) if len(target) else None


def fit(args, argv: list[str] | None) -> dict:
    """The fit command: held-out errors of a fit on 1 - 1/every of the walks, then the
    net fitted on every walk, saved."""
    data = PairSet.concat([PairSet.load(d) for d in args.data])
    if not data.rescue.any():
        raise ValueError(f"{args.data} hold no rescue sample: nothing to distil")
    hidden = [int(h) for h in args.hidden.split(",") if h.strip()]
    kw = {"hidden": hidden, "iterations": args.iterations, "batch": args.batch,
          "lr": args.lr, "seed": args.seed}  # fmt: skip
    w = data.weights(args.rescue_weight)
    doc = {"data": [str(d) for d in args.data], "samples": len(data),
           "rescue_samples": int(data.rescue.sum()),
           "rescue_walks": int(np.unique(data.seed[data.rescue]).size),
           "rescue_weight": args.rescue_weight, "teacher": setting(data.meta, "teacher"),
           **kw}  # fmt: skip
    t0 = time.time()
    if args.holdout_every:
        val = data.held_out(args.holdout_every)
        net = fit_mlp(data.obs[~val], data.res[~val], w[~val], data.columns, **kw)
        errs = {}
        for name, mask in (("train", ~val), ("held_out", val)):
            for kind, m in (("rescue", data.rescue), ("survivor", ~data.rescue)):
                sel = mask & m
                y = data.res[sel]
                p = net.predict(data.obs[sel]) if sel.any() else y
                errs[f"{name}_{kind}"] = {"samples": int(sel.sum()), "mse": mse(p, y),
                                          "mse_zero": mse(np.zeros_like(y), y)}  # fmt: skip
        doc["holdout_every"], doc["errors"] = args.holdout_every, errs
    net = fit_mlp(data.obs, data.res, w, data.columns, **kw)
    net.save(args.out)
    doc.update(net=str(args.out), command=command_line(PROG, argv), commit=git_commit(),
               wall_s=time.time() - t0)  # fmt: skip
    return doc


def test_job(job: dict) -> dict:
    """Worker: (b) (gate None) or (b) + the net on a chunk of seeds; each walk's fall."""
    env, ctrl, _ = _arm(job["preset"])
    if job["gate"] is not None:
        fitted = FittedNet.load(Path(job["net"]))
        ctrl = DistilledResidual(env, ctrl, fitted, job["scale"], job["gate"], job["window_s"])
    t0 = time.time()
    falls, rms = [], []
    for s in job["seeds"]:
        falls.append(bool(run_episode(env, ctrl, s)["fell"]))
        if job["gate"] is not None:  # the residual's size while it acted, task units
            n = max(ctrl.acting_steps, 1)
            rms.append(float(np.sqrt(ctrl.residual_sq.sum() / (4 * n))))
    return {**job, "fell": falls, "residual_rms": rms, "wall_s": time.time() - t0}


def test(args, argv: list[str] | None) -> dict:
    """The test command: (b) and every variant on the test seeds, paired with (b)."""
    FittedNet.load(args.net)  # a bad file is refused before any walk
    variants = [("imu-ankle", None, 0.0)]
    for text in args.variant or ["none=1"]:
        gate, sep, scales = text.partition("=")
        if not sep or gate not in GATES:
            raise ValueError(f"--variant must be GATE=S1,S2 with GATE one of {GATES}, got {text!r}")
        try:
            values = [float(s) for s in scales.split(",") if s.strip()]
        except ValueError:
            raise ValueError(f"--variant {text!r}: scales must be numbers") from None
        if not values or not all(np.isfinite(v) and v >= 0 for v in values):
            raise ValueError(f"--variant {text!r}: give finite scales >= 0")
        variants += [(f"distilled gate={gate} scale={v:g}", gate, v) for v in values]
    if not args.window_s > 0:
        raise ValueError(f"--window-s must be > 0, got {args.window_s}")
    seeds = list(range(TEST_SEED, TEST_SEED + args.episodes))
    chunks = [seeds[i : i + 10] for i in range(0, len(seeds), 10)]
    jobs = [{"preset": args.preset, "net": str(args.net), "gate": g, "scale": s,
             "window_s": args.window_s, "seeds": c, "name": name}
            for name, g, s in variants for c in chunks]  # fmt: skip
    t0 = time.time()
    with mp.get_context("fork").Pool(min(args.workers, len(jobs))) as pool:
        done = pool.map(test_job, jobs, chunksize=1)
    rows = []
    for name, gate, scale in variants:
        falls = [f for d in done if d["name"] == name for f in d["fell"]]
        k = sum(falls)
        row = {"name": name, "gate": gate, "scale": scale, "falls": k, "episodes": len(falls),
               "fall_rate": k / len(falls), "ci95": list(wilson(k, len(falls))),
               "wall_s": sum(d["wall_s"] for d in done if d["name"] == name),
               "fell": [int(f) for f in falls]}  # fmt: skip
        if gate is not None:
            b_fell = [bool(f) for f in rows[0]["fell"]]
            row["vs_imu_ankle"] = paired(falls, b_fell)
            rms = np.array([x for d in done if d["name"] == name for x in d["residual_rms"]])
            row["residual_rms"] = rms.round(5).tolist()
            row["residual_rms_mean"] = {
                "b_survives": float(rms[~np.array(b_fell)].mean()) if not all(b_fell) else None,
                "b_falls": float(rms[np.array(b_fell)].mean()) if any(b_fell) else None,
            }
        rows.append(row)
    doc = {"net": str(args.net), "preset": args.preset, "seeds": [seeds[0], seeds[-1]],
           "window_s": args.window_s, "rows": rows}  # fmt: skip
    if args.preset == "full" and PART1.exists():
        part1 = json.loads(PART1.read_text())["arms"]["imu-ankle"]["fell"][: len(seeds)]
        doc["imu_ankle_as_in_part1"] = [int(f) for f in part1] == rows[0]["fell"]
    doc.update(command=command_line(PROG, argv), commit=git_commit(), wall_s=time.time() - t0)
    return doc


def markdown(doc: dict) -> str:
    """A test document's rows as a table, paired with (b)."""
    lines = ["| policy | falls | fall rate % [95% Wilson] | vs (b), points [95% CI] | McNemar p "
             "| residual rms, walks (b) survives / falls |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for r in doc["rows"]:
        rate = f"{100 * r['fall_rate']:.1f} [{100 * r['ci95'][0]:.1f}, {100 * r['ci95'][1]:.1f}]"
        diff, p = "-", "-"
        if "vs_imu_ankle" in r:
            v = r["vs_imu_ankle"]
            diff = f"{v['diff_points']:+.1f} [{v['ci95'][0]:+.1f}, {v['ci95'][1]:+.1f}]"
            p = f"{v['p']:.2g}"
        rms = "-"
        if "residual_rms_mean" in r:
            m = r["residual_rms_mean"]
            rms = " / ".join(
                "-" if m[k] is None else f"{m[k]:.3f}" for k in ("b_survives", "b_falls")
            )
        lines.append(
            f"| {r['name']} | {r['falls']}/{r['episodes']} | {rate} | {diff} | {p} | {rms} |"
        )
    return "\n".join(lines)


def _write(doc: dict, path: Path | None) -> None:
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=1))


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser(PROG, __doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("collect", help="oracle rescues and (b)'s survivals as pairs")
    c.add_argument("--first-seed", type=int, default=5_000_000)
    c.add_argument("--episodes", type=positive_int, default=300)
    c.add_argument("--workers", type=positive_int, default=2)
    c.add_argument("--preset", choices=sorted(PRESETS), default="full")
    c.add_argument("--segments", type=positive_int, default=10)
    c.add_argument("--segment-s", type=float, default=0.2)
    c.add_argument("--population", type=positive_int, default=24)
    c.add_argument("--elites", type=positive_int, default=6)
    c.add_argument("--iterations", type=positive_int, default=8)
    c.add_argument("--std0", type=float, default=0.5)
    c.add_argument("--teacher", choices=TEACHERS, default="first",
                   help="a rescue's label: the search's first survivor, or the least-norm "
                   "rescue found by shrinking it (training.oracle.smallest_rescue)")  # fmt: skip
    c.add_argument("--shrink-population", type=positive_int, default=16)
    c.add_argument("--shrink-elites", type=positive_int, default=4)
    c.add_argument("--shrink-iterations", type=int, default=6)
    c.add_argument("--shrink-std-rel", type=float, default=0.3)
    c.add_argument("--out", type=Path, required=True, help="the data set (.npz)")
    c.add_argument("--doc", type=Path, help="also write the run's record (JSON, no samples)")
    f = sub.add_parser("fit", help="fit the MLP to a collected data set")
    f.add_argument("--data", type=Path, nargs="+", required=True,
                   help="collected data sets (.npz), fitted together")  # fmt: skip
    f.add_argument("--out", type=Path, required=True, help="the fitted net (.pt)")
    f.add_argument("--hidden", default="128,128")
    f.add_argument("--iterations", type=positive_int, default=3000)
    f.add_argument("--batch", type=positive_int, default=512)
    f.add_argument("--lr", type=float, default=1e-3)
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--rescue-weight", type=float, default=1.0,
                   help="loss weight of a rescue sample (a survivor's: 1)")  # fmt: skip
    f.add_argument("--holdout-every", type=int, default=5,
                   help="hold out every N-th walk for the error report (0: no report)")  # fmt: skip
    f.add_argument("--doc", type=Path, help="write the fit's record (JSON)")
    t = sub.add_parser("test", help="(b) + the net on the test seeds, paired with (b)")
    t.add_argument("--net", type=Path, required=True)
    t.add_argument("--episodes", type=positive_int, default=200)
    t.add_argument("--workers", type=positive_int, default=2)
    t.add_argument("--preset", choices=sorted(PRESETS), default="full")
    t.add_argument("--variant", action="append", metavar="GATE=S1,S2",
                   help=f"gate ({', '.join(GATES)}) and residual scales; repeatable "
                   "(default none=1)")  # fmt: skip
    t.add_argument("--window-s", type=float, default=2.0, help="the push gate's length [s]")
    t.add_argument("--out", type=Path, help="write the document (JSON)")
    args = ap.parse_args(argv)
    try:
        if args.command == "collect":
            doc = collect(args, argv)
            print(json.dumps(doc["summary"], indent=1))
            _write(doc, args.doc)
        elif args.command == "fit":
            if args.holdout_every and args.holdout_every < 2:
                raise ValueError(f"--holdout-every must be 0 or >= 2, got {args.holdout_every}")
            doc = fit(args, argv)
            print(json.dumps({k: doc[k] for k in ("samples", "rescue_samples", "rescue_walks")}))
            for k, e in doc.get("errors", {}).items():
                print(f"{k}: {e['samples']} samples, MSE {e['mse']} (predicting 0: "
                      f"{e['mse_zero']})")  # fmt: skip
            _write(doc, args.doc)
        else:
            doc = test(args, argv)
            print(markdown(doc))
            if "imu_ankle_as_in_part1" in doc:
                print("(b) falls as in part 1's test walks:", doc["imu_ankle_as_in_part1"])
            _write(doc, args.out)
    except (ValueError, FileNotFoundError) as exc:
        fail(ap, exc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
