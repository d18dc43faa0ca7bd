"""The residual-policy grid: train, test on the paired test episodes, report; resumable.

    python -m training.tools.rl_grid --out OUT --feedback none --seeds 0 1 2 \
        [--preset pilot] [--steps N] [--test-episodes 600] [--workers 2]
    python -m training.tools.rl_grid --out OUT ... --status      # progress only

Stages, each resuming where it stopped (run the same command again):

1. training: one `training.tools.rl_run` process per (condition, seed), at most
   ``--workers`` at a time, each continuing from its last checkpoint
   (``OUT/runs/<feedback>-s<seed>/``, log in ``log.txt`` there); a finished run
   given more ``--steps`` continues from its end (`training.rl_train.run`), in a
   new ``--out`` holding a copy of its ``runs/`` (its old test chunks stay with
   the shorter run);
2. test: every finished policy, deterministic, on the feedback experiment's test
   episodes (seeds 2000000 onwards, the same pushes, payloads, friction and noise
   as every part-1 arm), in chunk files (``OUT/episodes/``); controller (b) is
   re-run on the monitoring episodes (for the curves) and on the first test chunk
   (a check that it still falls exactly where the committed part-1 run fell);
3. report (`training.rl_report`): ``summary.json`` (``"kind": "rl"`` arms with
   their ``"seeds"``), ``results.md``, ``training_curves.png``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from training.config import FEEDBACKS
from training.experiment import SELECT_SEED, TEST_SEED, git_commit, run_episode
from training.resume import write_json
from training.rl_checkpoint import load_policy
from training.tools._cli import parser

CHUNK = 50
"""Test episodes per chunk file."""


def run_dir(out: Path, feedback: str, seed: int) -> Path:
    """The run folder of (condition, seed)."""
    return out / "runs" / f"{feedback}-s{seed}"


def _trained_steps(d: Path) -> int | None:
    """The steps of a finished run folder, None if it has not finished."""
    done = d / "done.json"
    return int(json.loads(done.read_text())["steps"]) if done.exists() else None


def _train(args: tuple) -> int:
    out, feedback, seed, preset, steps, overrides, total = args
    d = run_dir(Path(out), feedback, seed)
    d.mkdir(parents=True, exist_ok=True)
    finished = _trained_steps(d)
    if finished is not None and finished >= total:
        return 0
    cmd = [
        sys.executable,
        "-m",
        "training.tools.rl_run",
        "--feedback",
        feedback,
        "--seed",
        str(seed),
        "--run-dir",
        str(d),
        "--preset",
        preset,
    ]
    if steps is not None:
        cmd += ["--steps", str(steps)]
    cmd += list(overrides)
    with open(d / "log.txt", "a", encoding="utf-8") as log:
        log.write(f"# {time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())} UTC: {' '.join(cmd)}\n")
        log.flush()
        rc = subprocess.run(
            cmd, stdout=log, stderr=subprocess.STDOUT, cwd=Path(__file__).resolve().parents[2]
        ).returncode
    if rc:
        print(f"  {d.name}: exit code {rc}, see {d / 'log.txt'}", flush=True)
    return rc


def _chunk_path(out: Path, arm: str, split: str, first: int) -> Path:
    return out / "episodes" / arm / f"{split}-{first}.json"


def _episodes(job: tuple) -> str:
    """Worker: one chunk of episodes of a run's policy (or of controller (b))."""
    import torch

    from training.envs import make_env

    out, arm, split, seeds, source = job
    path = _chunk_path(Path(out), arm, split, seeds[0])
    if path.exists():
        return str(path)
    torch.set_num_threads(1)
    t0 = time.time()
    if arm == "imu-ankle":
        from training.config import load_saved_config
        from training.residual import base_controller

        cfg, extra = load_saved_config(Path(out) / "runs" / source / "config.yml")
        base = extra["base_params"]
        env = make_env("none", cfg.task, pushes_per_episode=cfg.eval.pushes_per_episode)
        ctrl = base_controller(env, {"kp": base["kp"], "kd_s": base["kd_s"]})
    else:
        factory, cfg, extra = load_policy(Path(out) / "runs" / arm)
        env = make_env(extra["feedback"], cfg.task, pushes_per_episode=cfg.eval.pushes_per_episode)
        ctrl = factory(env)
    rows = [run_episode(env, ctrl, s) for s in seeds]
    env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"arm": arm, "split": split, "rows": rows, "wall_s": time.time() - t0}
    if arm != "imu-ankle":  # which policy played them (a run can be extended later)
        doc["policy_steps"] = _trained_steps(Path(out) / "runs" / arm)
    write_json(path, doc)
    return str(path)


def episode_jobs(out: Path, runs: list[str], test_episodes: int, monitor_episodes: int) -> list:
    """Every chunk of the test stage, as (out, arm, split, seeds, source run): each run's
    test episodes, and controller (b)'s monitoring episodes and first test chunk (in the
    task of the first run)."""
    first = list(range(TEST_SEED, TEST_SEED + min(CHUNK, test_episodes)))
    monitor = list(range(SELECT_SEED, SELECT_SEED + monitor_episodes))
    jobs = [
        (str(out), "imu-ankle", "monitor", monitor, runs[0]),
        (str(out), "imu-ankle", "test", first, runs[0]),
    ]
    for name in runs:
        for i in range(0, test_episodes, CHUNK):
            seeds = list(range(TEST_SEED + i, TEST_SEED + min(i + CHUNK, test_episodes)))
            jobs.append((str(out), name, "test", seeds, name))
    return jobs


def _chunk_task(job: tuple, wait) -> int:
    """Run one chunk in its own process once its source run has trained."""
    out, arm, split, seeds, source = job
    path = _chunk_path(Path(out), arm, split, seeds[0])
    if path.exists() and arm == "imu-ankle":
        return 0
    if wait.result():
        return 1
    if path.exists():
        return _check_chunk(path, Path(out) / "runs" / arm)
    cmd = [
        sys.executable,
        "-m",
        "training.tools.rl_grid",
        "--out",
        out,
        "--chunk",
        arm,
        split,
        str(seeds[0]),
        str(len(seeds)),
        source,
    ]
    log = Path(out) / "episodes.log"
    with open(log, "a", encoding="utf-8") as f:
        rc = subprocess.run(
            cmd, stdout=f, stderr=subprocess.STDOUT, cwd=Path(__file__).resolve().parents[2]
        ).returncode
    print(
        f"  {arm} {split}-{seeds[0]}: {'done' if rc == 0 else f'exit code {rc}, see {log}'} "
        f"({time.strftime('%H:%M:%S', time.gmtime())} UTC)",
        flush=True,
    )
    return rc


def _check_chunk(path: Path, run: Path) -> int:
    """0 if a kept test chunk was played by the run's current policy, else 1 with the
    reason: a run extended after its test must not report its shorter self's walks."""
    recorded = json.loads(path.read_text()).get("policy_steps")
    steps = _trained_steps(run)
    extended = any(run.glob("done-*.json"))
    if recorded == steps or (recorded is None and not extended):
        return 0
    print(
        f"  {path}: played by the policy of {recorded or 'an earlier'} steps, the run now "
        f"has {steps}; move {path.parent} aside to test the longer policy",
        flush=True,
    )
    return 1


def claim(out: Path) -> None:
    """Refuse to start while another grid process works in ``out`` (two would train the
    same runs at once); otherwise note this process's id in ``out/grid.pid``."""
    pid_file = out / "grid.pid"
    if pid_file.exists():
        try:
            pid = int(pid_file.read_text().split()[0])
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except (ValueError, IndexError, OSError):
            cmdline = b""
        if b"rl_grid" in cmdline and pid != os.getpid():
            raise SystemExit(f"another grid (pid {pid}) is running in {out}; poll it with --status")
    pid_file.write_text(f"{os.getpid()}\n")


def status(out: Path, names: list[str]) -> str:
    """One line per run: steps so far, last monitoring fall rate, state."""
    lines = []
    for name in names:
        d = out / "runs" / name
        curve = d / "curve.json"
        state = "done" if (d / "done.json").exists() else "training"
        if curve.exists():
            mon = json.loads(curve.read_text())["monitor"]
            steps, rate = mon[-1]["steps"], mon[-1]["fall_rate"]
            lines.append(f"{name}: {steps} steps, monitoring falls {100 * rate:.1f}%, {state}")
        else:
            lines.append(f"{name}: no checkpoint yet")
    done = len(list((out / "episodes").glob("*/test-*.json"))) if (out / "episodes").exists() else 0
    lines.append(f"test chunk files: {done}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = parser("training.tools.rl_grid", __doc__)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--feedback", nargs="+", choices=FEEDBACKS, default=["none"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--preset", default="pilot")
    ap.add_argument("--steps", type=int, default=None, help="override n_timesteps")
    ap.add_argument("--test-episodes", type=int, default=600)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--status", action="store_true", help="print progress and exit")
    ap.add_argument(
        "--chunk",
        nargs=5,
        metavar=("ARM", "SPLIT", "FIRST", "N", "SOURCE"),
        help="(internal) run one chunk of episodes",
    )
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="config keys (rl_run)")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    names = [f"{f}-s{s}" for f in args.feedback for s in args.seeds]
    if args.status:
        print(status(args.out, names))
        return 0
    if args.chunk:
        arm, split, first, n, source = args.chunk
        seeds = list(range(int(first), int(first) + int(n)))
        print(_episodes((str(args.out), arm, split, seeds, source)), flush=True)
        return 0
    from training.rl_train import residual_config

    over = [*args.overrides, *([f"n_timesteps={args.steps}"] if args.steps else [])]
    resolved = residual_config(args.preset, over)
    monitor_episodes, total = resolved.eval.episodes, resolved.n_timesteps
    for n in names:  # a finished run asked for more steps continues (rl_train.run)...
        finished = _trained_steps(args.out / "runs" / n)
        if finished is not None and finished < total and (args.out / "episodes" / n).exists():
            # ...but not under test chunks of its shorter self
            ap.error(
                f"{n} finished at {finished} steps and has test episodes in "
                f"{args.out / 'episodes' / n}; to extend it to {total} steps copy "
                f"{args.out / 'runs'} into a new --out and run the grid there"
            )
    args.out.mkdir(parents=True, exist_ok=True)
    claim(args.out)
    cmd = "python -m training.tools.rl_grid " + " ".join(sys.argv[1:] if argv is None else argv)
    with open(args.out / "command.txt", "a", encoding="utf-8") as f:
        f.write(
            f"{time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())} UTC: {cmd}\n"
            f"commit {git_commit()}\n"
        )
    t0 = time.time()
    chunks = episode_jobs(args.out, names, args.test_episodes, monitor_episodes)
    print(f"{len(names)} runs and {len(chunks)} test chunks, {args.workers} at a time", flush=True)
    # one queue: the runs first, then the chunks, each chunk waiting for its run only, so
    # a worker freed by a finished run tests it while the other still trains
    with ThreadPoolExecutor(args.workers) as pool:
        trained = {
            n: pool.submit(
                _train,
                (
                    str(args.out),
                    n.rsplit("-s", 1)[0],
                    int(n.rsplit("-s", 1)[1]),
                    args.preset,
                    args.steps,
                    args.overrides,
                    total,
                ),
            )
            for n in names
        }
        tested = [pool.submit(_chunk_task, j, trained[j[4]]) for j in chunks]
        codes = [f.result() for f in trained.values()] + [f.result() for f in tested]
    if any(codes):
        print("some runs or chunks failed; fix and run the same command again", flush=True)
        return 1
    from training.rl_report import write_report

    summary = write_report(args.out, names, args.test_episodes, args.preset)
    print(f"done in {time.time() - t0:.0f} s: {summary['gate']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
