"""The comparison: no forces vs estimated forces vs sensed forces, over training seeds.

    python -m training.tools.compare --preset {quick,full} [--out DIR] [--seeds 0 1 2]
        [--steps N] [--test-episodes N] [--video-steps N] [--address ADDR] [--no-ray]
        [--workers N] [--to-docs NAME] [key=value ...]

Trains every (condition, seed) of the preset (`training.grid`: same config,
budget and seeds for all three conditions), tests each run's selected
checkpoint (``best_model.zip``) deterministically on the same seeded test
episodes, and the scripted walker (zero action) on them too, then writes into
``--out`` (default ``out/compare-<preset>``):

| file | content |
|---|---|
| ``results.md`` | per condition, mean +- std over seeds of the test figures (below) |
| ``results.json`` | every run's summary and the per-episode rows |
| ``curves.png`` | selection-evaluation return and fall rate against training steps |
| ``videos/<condition>.gif`` | the best seed's policy of each condition |
| ``runs/<algo>-<condition>-s<seed>/`` | the run folders (`training.train`) |
| ``command.txt`` | the command that made it |

``--to-docs NAME`` also copies the report (not the run folders or videos) into
the repository's ``docs/results/NAME/``: regenerating committed results is asked
for, never a default.

With Ray installed the grid runs as Ray tasks (``ray.init(address=...)``: local
by default, a cluster with ``--address``; on a cluster ``--out`` must be a
folder every node sees at the same path); without it, or with ``--no-ray``, the
runs go one after another, or ``--workers N`` at a time in local processes. A
line is printed as each run ends. The scripted walker's test episodes run
beside the grid, and the videos after it, through the same engine.

Everything resumes (`training.resume`): a stopped comparison is restarted with
the same command, and only what is missing runs.

Test figures: return, fall rate, CoM distance, forward-velocity RMSE, and the
estimator's corner-force and CoP RMSE in the policy's own rollouts, and each
condition's training frames/s (selection evaluations included; runs that shared
the machine share its cores); then one row per run.
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from collections.abc import Sequence
from pathlib import Path

from suralp_env.cli import command_line, positive_int
from training.engine import Call, Engine, EngineError
from training.evaluation import EPISODE_KEYS, summarize
from training.grid import PRESETS, Preset, execute_grid, grid_jobs
from training.grid_report import best_runs, paired_table, plot_curves, results_table
from training.resume import video_of_run, write_json, zero_action_rows
from training.tools._cli import USER_ERRORS, fail, parser

MODULE = "training.tools.compare"
REPORT_FILES = ("results.md", "results.json", "curves.png", "zero_action.json", "command.txt")
"""What ``--to-docs`` copies into ``docs/results/<NAME>/``."""
DOCS_RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
"""The repository's committed results."""


def compare(
    preset: Preset,
    out: str | Path,
    algo: str = "ppo",
    extra_overrides: Sequence[str] | None = None,
    *,
    address: str | None = None,
    use_ray: bool = True,
    workers: int = 1,
    command: str | None = None,
    progress: bool = True,
) -> Path:
    """Run the grid and write the report (module docstring); return the output folder.

    The grid goes through `training.grid.execute_grid` (what `run_grid` runs), with
    the scripted walker's test episodes beside it; then the videos of each
    condition's best seed, through the same engine. ``command`` goes to
    ``command.txt`` (None: this process's, ``python -m training.tools.compare ...``).

    Raises:
        training.config.ConfigError: a bad override, before anything runs.
        training.engine.EngineError: the engine cannot run as asked.
    """
    out = Path(out)
    jobs = grid_jobs(preset, out, algo, extra_overrides)  # checks the overrides first
    engine = Engine(address, use_ray, workers, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    (out / "command.txt").write_text((command or command_line(MODULE)) + "\n", encoding="utf-8")
    t0 = time.perf_counter()
    cfg = jobs[0].config()
    pushes = cfg.eval.pushes_per_episode
    zero_args = (cfg.task, preset.test_episodes, pushes, str(out / "zero_action.json"))
    outcome = execute_grid(jobs, engine, beside=[Call(zero_action_rows, zero_args, "zero action")])
    results, base_rows = outcome.runs, outcome.beside[0]
    baseline = summarize(base_rows)
    table = results_table(results, baseline, preset.test_episodes, pushes)
    table += "\n" + paired_table(results, base_rows)
    (out / "results.md").write_text(table, encoding="utf-8")
    plot_curves(results, out / "curves.png")
    best = best_runs(results)
    video_calls = [
        Call(
            video_of_run,
            (r["run_dir"], fb, str(out / "videos" / f"{fb}.gif"), preset.video_steps),
            f"video {fb}",
        )  # fmt: skip
        for fb, r in best.items()
    ]
    videos = dict(zip(best, engine.map(video_calls, what="videos"), strict=True))
    doc = {
        "preset": dataclasses.asdict(preset),
        "algo": algo,
        "extra_overrides": list(extra_overrides or []),
        "episode_keys": list(EPISODE_KEYS),
        "zero_action": {"summary": baseline, "episodes": base_rows},
        "runs": results,
        "videos": videos,
        "wall_s": time.perf_counter() - t0,
    }
    write_json(out / "results.json", doc)
    print(table)
    print(f"report in {out} ({doc['wall_s']:.0f} s)")
    return out


def _plain_name(name: str) -> bool:
    return bool(name) and Path(name).name == name and name not in (".", "..")


def copy_to_docs(report: Path, name: str, docs: Path = DOCS_RESULTS) -> Path:
    """Copy a report's `REPORT_FILES` into ``docs/NAME/``; return that folder.

    Raises:
        ValueError: ``name`` is not a plain folder name.
    """
    if not _plain_name(name):
        raise ValueError(f"--to-docs takes a folder name under docs/results, got {name!r}")
    dest = docs / name
    dest.mkdir(parents=True, exist_ok=True)
    for f in REPORT_FILES:
        shutil.copy2(report / f, dest / f)
    return dest


def build_parser():
    """The command line's parser (module docstring)."""
    ap = parser(MODULE, __doc__)
    ap.add_argument("--preset", choices=sorted(PRESETS), default="quick", help="grid size")
    ap.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="the SB3 algorithm")
    ap.add_argument("--out", default=None, help="output folder (default: out/compare-<preset>)")
    ap.add_argument(
        "--seeds", type=int, nargs="+", default=None, help="training seeds (default: preset's)"
    )
    ap.add_argument(
        "--steps", type=positive_int, default=None, help="env steps per run (default: the preset's)"
    )
    ap.add_argument(
        "--test-episodes",
        type=positive_int,
        default=None,
        help="test episodes (default: the preset's)",
    )
    ap.add_argument(
        "--video-steps",
        type=int,
        default=None,
        help="video length cap, control steps of 10 ms (default: the preset's)",
    )
    ap.add_argument(
        "--address", default=None, help="Ray cluster address, host:port (default: a local Ray)"
    )
    ap.add_argument("--no-ray", action="store_true", help="run locally even with Ray")
    ap.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="local runs at a time without Ray (1: in turn)",
    )
    ap.add_argument(
        "--to-docs", default=None, metavar="NAME", help="also copy the report to docs/results/NAME"
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config keys")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (None: this process's); return the exit status."""
    ap = build_parser()
    args = ap.parse_args(argv)
    changes = {
        "seeds": None if args.seeds is None else tuple(args.seeds),
        "steps": args.steps,
        "test_episodes": args.test_episodes,
        "video_steps": args.video_steps,
    }
    preset = dataclasses.replace(
        PRESETS[args.preset], **{k: v for k, v in changes.items() if v is not None}
    )
    if min(preset.seeds) < 0:
        fail(ap, f"--seeds must be >= 0, got {list(preset.seeds)}")
    if preset.video_steps is not None and preset.video_steps < 2:
        fail(ap, f"--video-steps must be >= 2, got {preset.video_steps}")
    if args.to_docs is not None and not _plain_name(args.to_docs):
        fail(ap, f"--to-docs takes a folder name under docs/results, got {args.to_docs!r}")
    try:
        report = compare(
            preset,
            args.out or f"out/compare-{args.preset}",
            args.algo,
            list(args.overrides),
            address=args.address,
            use_ray=not args.no_ray,
            workers=args.workers,
            command=command_line(MODULE, argv),
            progress=not args.no_progress,
        )
        if args.to_docs is not None:
            print(f"report copied to {copy_to_docs(report, args.to_docs)}")
    except (*USER_ERRORS, EngineError) as e:
        fail(ap, e)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
