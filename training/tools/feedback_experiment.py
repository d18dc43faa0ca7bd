"""The feedback experiment, deterministic arms: do estimated forces buy what sensors buy?

    python -m training.tools.feedback_experiment --out out/feedback --workers 2
    python -m training.tools.feedback_experiment --preset quick --out out/feedback-quick

Arms (`ARMS`), each a `training.controllers` controller acting in the same
push-recovery task (`training.envs.make_env`, IMU attitude filter on):

| arm | controller | force features it sees |
|---|---|---|
| ``walker`` | (a) the scripted walker, zero action | none |
| ``imu-ankle`` | (b) IMU ankle stabiliser | none |
| ``cop-sensed`` | (c) (b) + ZMP feedback | simulated load cells |
| ``cop-estimated-effort-aware`` | (c) | the `effort-aware` estimator |
| ``cop-estimated-paper`` | (c) | the paper's estimator |

Episodes: one 0.1 s push of U(250, 500) N in a random horizontal direction,
starting uniformly in [1.0, 4.6] s (two strides: every gait phase), payload
U(0, 10) kg, friction U(0.7, 1.0), realistic IMU, encoder, motor-current and
load-cell noise; the 10.1 s walk, so >= 5.4 s follow the push. A fall is the
env's termination: trunk below 0.45 m or tilted beyond 0.7 rad. Every arm runs
the same seeds, and every random stream of an episode derives from its seed
(`suralp_env.streams`), so the arms meet the same pushes, payloads and noise.

Procedure: (b)'s gains (attitude-filter gain, tilt gain, rate lead) are chosen
on a grid over the selection episodes; each (c) arm then keeps (b)'s gains and
chooses its ZMP gain on the same grid over the same selection episodes; every
arm is then run with its chosen gains on the test episodes (disjoint seeds).
Selection picks the lowest fall rate (ties: the first grid point).

Work is split into chunks of episodes written as JSON files under ``--out``;
a stopped run resumes where it stopped (finished chunks are kept). The report
(``summary.json``, ``results.md``, ``fall_rates.png``, GIFs) is rewritten
from the chunk files at the end of every run.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from pathlib import Path

import numpy as np

from suralp_env.cli import command_line, positive_int
from training.experiment import (
    ARM,
    ARMS,
    PRESETS,
    SELECT_SEED,
    TEST_SEED,
    Preset,
    git_commit,
    make_arm_env,
    run_episode,
)
from training.tools._cli import parser


# ---------------------------------------------------------------------- chunks
def _pkey(params: dict[str, float]) -> str:
    return "_".join(f"{k}={v:g}" for k, v in sorted(params.items())) or "default"


def _chunk_path(out: Path, arm: str, params: dict, split: str, first: int) -> Path:
    return out / "episodes" / arm / _pkey(params) / f"{split}-{first}.json"


def _run_chunk(job: tuple) -> tuple[str, float]:
    """Worker: run one chunk of episodes and write it atomically."""
    out, arm_name, params, split, seeds, preset_name = job
    path = _chunk_path(Path(out), arm_name, params, split, seeds[0])
    if path.exists():
        return str(path), 0.0
    t0 = time.time()
    env, ctrl = make_arm_env(ARM[arm_name], PRESETS[preset_name], params)
    rows = [run_episode(env, ctrl, s) for s in seeds]
    env.close()
    doc = {"arm": arm_name, "params": params, "split": split, "rows": rows,
           "wall_s": time.time() - t0}  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, path)
    return str(path), time.time() - t0


def _seeds(split: str, preset: Preset) -> list[int]:
    if split == "select":
        return list(range(SELECT_SEED, SELECT_SEED + preset.select_episodes))
    return list(range(TEST_SEED, TEST_SEED + preset.test_episodes))


def _jobs(out: Path, arm: str, grid, split: str, preset_name: str) -> list[tuple]:
    preset = PRESETS[preset_name]
    seeds = _seeds(split, preset)
    return [
        (str(out), arm, dict(p), split, seeds[i : i + preset.chunk], preset_name)
        for p in grid
        for i in range(0, len(seeds), preset.chunk)
    ]


def _run(jobs: list[tuple], workers: int, what: str) -> None:
    todo = [j for j in jobs if not _chunk_path(Path(j[0]), j[1], j[2], j[3], j[4][0]).exists()]
    print(f"{what}: {len(jobs) - len(todo)}/{len(jobs)} chunks already done", flush=True)
    if not todo:
        return
    from tqdm.auto import tqdm

    ctx = mp.get_context("fork")
    with ctx.Pool(workers) as pool, tqdm(total=len(todo), desc=what, unit="chunk") as bar:
        for path, wall in pool.imap_unordered(_run_chunk, todo):
            bar.update()
            bar.write(f"  {Path(path).relative_to(jobs[0][0])} {wall:.0f} s")


def load_rows(out: Path, arm: str, params: dict, split: str, preset: Preset) -> list[dict]:
    """Episode rows of an arm's parameter point, in seed order (all chunks must exist)."""
    seeds = _seeds(split, preset)
    rows = []
    for i in range(0, len(seeds), preset.chunk):
        path = _chunk_path(out, arm, params, split, seeds[i])
        rows += json.loads(path.read_text())["rows"]
    return rows


def _select(out: Path, arm: str, grid, preset: Preset) -> tuple[dict, list[dict]]:
    table = []
    for p in grid:
        rows = load_rows(out, arm, p, "select", preset)
        table.append({"params": p, "fall_rate": float(np.mean([r["fell"] for r in rows]))})
    best = min(range(len(table)), key=lambda i: table[i]["fall_rate"])  # ties: first
    return dict(table[best]["params"]), table


# ---------------------------------------------------------------------- driver
def run_experiment(out: Path, preset_name: str, workers: int) -> dict:
    """Selection, then test, then the report; resumes from the chunk files."""
    preset = PRESETS[preset_name]
    out.mkdir(parents=True, exist_ok=True)
    _run(
        _jobs(out, "walker", [{}], "select", preset_name)
        + _jobs(out, "imu-ankle", preset.imu_grid, "select", preset_name),
        workers,
        "selection of (b)",
    )
    best_b, table_b = _select(out, "imu-ankle", preset.imu_grid, preset)
    cop_grid = [dict(best_b, kz_rad_per_m=kz) for kz in preset.kz_grid]
    cop_arms = [a.name for a in ARMS if a.controller == "cop-feedback"]
    _run(
        sum((_jobs(out, a, cop_grid, "select", preset_name) for a in cop_arms), []),
        workers,
        "selection of (c)",
    )
    chosen = {"walker": {}, "imu-ankle": best_b}
    selection = {"imu-ankle": table_b}
    for a in cop_arms:
        chosen[a], selection[a] = _select(out, a, cop_grid, preset)
    # the most expensive arms first, so the pool's two workers end together
    order = sorted(ARMS, key=lambda a: (a.estimator is None, a.feedback == "none"))
    _run(
        sum((_jobs(out, a.name, [chosen[a.name]], "test", preset_name) for a in order), []),
        workers,
        "test",
    )
    (out / "chosen.json").write_text(json.dumps({"chosen": chosen, "selection": selection},
                                                indent=1))  # fmt: skip
    from training.tools.feedback_report import write_report

    return write_report(out, preset_name, chosen, selection)


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = parser("training.tools.feedback_experiment", __doc__)
    ap.add_argument("--out", type=Path, default=Path("out/feedback"),
                    help="output folder (default: %(default)s)")  # fmt: skip
    ap.add_argument("--preset", choices=sorted(PRESETS), default="full",
                    help="run size (default: %(default)s)")  # fmt: skip
    ap.add_argument("--workers", type=positive_int, default=2,
                    help="worker processes (default: %(default)s)")  # fmt: skip
    args = ap.parse_args(argv)
    cmd = command_line("training.tools.feedback_experiment", argv)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "command.txt").write_text(f"{cmd}\ncommit {git_commit()}\n")
    t0 = time.time()
    summary = run_experiment(args.out, args.preset, args.workers)
    print(f"done in {time.time() - t0:.0f} s; {len(summary['arms'])} arms -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
