"""The comparison: no forces vs estimated forces vs sensed forces, over training seeds.

    python -m training.compare --preset {quick,full} [--out DIR] [--seeds 0 1 2]
        [--steps N] [--test-episodes N] [--video-steps N] [--address ADDR] [--no-ray]
        [--workers N] [key=value ...]

Trains every (condition, seed) of the preset with `training.train` (same config,
budget and seeds for all three conditions), evaluates each run's selected
checkpoint (``best_model.zip``) deterministically on the same seeded test
episodes, and the scripted walker (zero action) on them too, then writes into
``--out``:

| file | content |
|---|---|
| ``results.md`` | per condition, mean +- std over seeds of the test figures (below) |
| ``results.json`` | every run's summary and the per-episode rows |
| ``curves.png`` | selection-evaluation return and fall rate against training steps |
| ``videos/<condition>.gif`` | the best seed's policy of each condition |
| ``runs/<algo>-<condition>-s<seed>/`` | the run folders (`training.train`) |
| ``command.txt`` | the command that made it |

With Ray installed the grid runs as Ray tasks (``ray.init(address=...)``: local
by default, a cluster with ``--address``); without it, or with ``--no-ray``, the
runs go one after another, or ``--workers N`` at a time in local processes.

The scripted walker's test episodes run beside the grid, and the videos after
it, through the same engine.

Everything resumes: a run whose folder already holds a ``test_eval.json`` made
with the same config is read back instead of trained again (only re-tested if
the test episodes changed or the file predates today's figures), as are
``zero_action.json`` and each video (with its ``.json`` note of the run it
shows), so a comparison stopped part-way is restarted with the same command.

Test figures: return, fall rate, CoM distance, forward-velocity RMSE, and the
estimator's corner-force and CoP RMSE in the policy's own rollouts, and each
condition's training frames/s (selection evaluations included; runs that shared
the machine share its cores); then one row per run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from training.config import FEEDBACKS, load_config
from training.envs import TEST_SEED
from training.evaluate import (
    EPISODE_KEYS,
    evaluate_policy_episodes,
    load_run,
    summarize,
    zero_policy,
)


@dataclass(frozen=True)
class Preset:
    """A comparison's size.

    Attributes:
        seeds: training seeds (each condition uses all of them).
        steps: training budget per run, env steps.
        overrides: config overrides applied to every run.
        test_episodes: seeded test episodes per policy (fall rate, distance, RMSE).
        video_steps: cap on the video episode's length (None: the whole episode).
    """

    seeds: tuple[int, ...]
    steps: int
    overrides: tuple[str, ...]
    test_episodes: int
    video_steps: int | None


PRESETS: dict[str, Preset] = {
    # a few minutes on 2 cores: proves the pipeline, learns nothing meaningful
    "quick": Preset(
        seeds=(0,),
        steps=6144,
        overrides=(
            "hyperparams.n_steps=512",
            "hyperparams.batch_size=256",
            "eval.freq=3072",
            "eval.episodes=2",
        ),
        test_episodes=3,
        video_steps=200,
    ),
    # the experiment, sized for ~1-2 h on this 2-core machine (--workers 2) from
    # the throughput measured in docs/training.md (DummyVecEnv was the faster
    # there; far below the ~1.5M steps the prototype suggests: raise --steps
    # where compute allows)
    "full": Preset(
        seeds=(0, 1, 2),
        steps=130_000,
        overrides=("eval.freq=32500", "eval.episodes=10", "vec_env=dummy"),
        test_episodes=30,
        video_steps=None,
    ),
}


def _job(
    algo: str,
    overrides: list[str],
    feedback: str,
    seed: int,
    run_dir: str,
    test_episodes: int,
    command: str,
) -> dict[str, Any]:
    """Train one (condition, seed) and evaluate its selected checkpoint on the test seeds.

    A finished run (its ``test_eval.json`` made from the same config, feedback,
    seed and test episodes) is read back instead. A trained run whose test had
    another number of episodes, or lacks some of today's `EPISODE_KEYS` (made by
    older code), keeps its policy: only its test episodes run again.
    """
    import torch

    from training.train import train

    cfg = load_config(algo, overrides)
    # as in training: more intra-op threads than cores slow each policy call ~4x
    torch.set_num_threads(cfg.torch_threads)
    done = _finished_job(run_dir, cfg, feedback, seed)
    if done is not None and done.get("test_episodes") == test_episodes and _has_all_keys(done):
        print(f"{feedback} seed {seed}: finished before, read from {run_dir}", flush=True)
        return done
    if done is None:
        # a test_eval.json of other settings must not outlive the run it described
        (Path(run_dir) / "test_eval.json").unlink(missing_ok=True)
        train(cfg, feedback, seed, run_dir, command=command, progress_bar=False)
    else:
        print(f"{feedback} seed {seed}: trained before, testing again", flush=True)
    run = load_run(run_dir, "best")
    t0 = time.perf_counter()
    rows = evaluate_policy_episodes(
        run.policy(),
        feedback,
        cfg.task,
        test_episodes,
        TEST_SEED,
        pushes_per_episode=cfg.eval.pushes_per_episode,
    )
    out = {
        "feedback": feedback,
        "seed": seed,
        "test_episodes": test_episodes,
        "config": dataclasses.asdict(cfg),
        "run_dir": run_dir,
        "summary": summarize(rows),
        "episodes": rows,
        "test_eval_wall_s": time.perf_counter() - t0,
        "train_time": (Path(run_dir) / "train_time.txt").read_text(encoding="utf-8"),
    }
    _write_json(Path(run_dir) / "test_eval.json", out)
    return out


def _write_json(path: Path, doc: Any) -> None:
    """Write atomically: a stopped process leaves the old file or the new, never half."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    os.replace(tmp, path)


def _jsonable(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples become lists): for comparisons."""
    return json.loads(json.dumps(value))


def _has_all_keys(doc: dict[str, Any]) -> bool:
    """Every episode row of a saved result holds today's `EPISODE_KEYS`."""
    return all(set(EPISODE_KEYS) <= set(row) for row in doc.get("episodes", [{}]))


def _finished_job(run_dir: str, cfg: Any, feedback: str, seed: int) -> dict[str, Any] | None:
    """The saved result of a run trained with this config, feedback and seed, or None."""
    path = Path(run_dir) / "test_eval.json"
    if not path.is_file() or not (Path(run_dir) / "best_model.zip").is_file():
        return None
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, json.JSONDecodeError):
        return None
    want = _jsonable(dataclasses.asdict(cfg))
    same = (
        doc.get("feedback") == feedback
        and doc.get("seed") == seed
        and _with_new_defaults(doc.get("config"), cfg) == want
    )
    if not same:
        return None
    doc["run_dir"] = run_dir  # where it is now (the folder may have moved)
    return doc


def _with_new_defaults(saved: Any, obj: Any) -> Any:
    """A saved config (JSON) with each field it lacks set to that field's default.

    A field added after a run was made did not exist for it: the run behaved as
    the field's default does, so it matches a config that keeps the default.
    """
    if not dataclasses.is_dataclass(obj) or not isinstance(saved, dict):
        return saved
    out = dict(saved)
    for f in dataclasses.fields(obj):
        if f.name in out:
            out[f.name] = _with_new_defaults(out[f.name], getattr(obj, f.name))
            continue
        if f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            continue
        value = dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
        out[f.name] = _jsonable(value)
    return out


def _grid_overrides(preset: Preset, extra_overrides: list[str] | None) -> list[str]:
    """Every run's config overrides: the preset's, its budget, then the caller's."""
    return [*preset.overrides, f"n_timesteps={preset.steps}", *(extra_overrides or [])]


def _ray_cpus(cfg: Any) -> int:
    """CPUs one run occupies: its worker processes with SubprocVecEnv, else one."""
    return cfg.n_envs if cfg.vec_env == "subproc" else 1


def grid_jobs(
    preset: Preset, out: Path, algo: str = "ppo", extra_overrides: list[str] | None = None
) -> list[tuple]:
    """The `_job` argument tuples of every (condition, seed), seed-major then `FEEDBACKS`."""
    overrides = _grid_overrides(preset, extra_overrides)
    load_config(algo, overrides)  # fail fast on a bad key, before any training
    jobs = []
    for seed in preset.seeds:
        for fb in FEEDBACKS:
            run_dir = str(out / "runs" / f"{algo}-{fb}-s{seed}")
            cmd = " ".join(
                ["python -m training.train", f"--algo {algo}", f"--feedback {fb}"]
                + [f"--seed {seed}", f"--run-dir {shlex.quote(run_dir)}"]
                + [shlex.quote(o) for o in overrides]
            )
            jobs.append((algo, overrides, fb, seed, run_dir, preset.test_episodes, cmd))
    return jobs


# slowest first, so that a pool's last job is a short one (docs/training.md)
_JOB_ORDER = {"estimated": 0, "sensed": 1, "none": 2}


def _call(fn, args: tuple) -> Any:
    return fn(*args)


class Engine:
    """Runs independent calls: as Ray tasks, in a local process pool, or in turn.

    A call is ``(fn, args, label, cpus)``: ``fn(*args)``, a label for the log and
    the CPUs it occupies (what a Ray task asks for).

    Args:
        address: Ray cluster address (None: a local Ray); needs Ray.
        use_ray: use Ray when it is installed (then ``workers`` is not used: Ray
            schedules by CPUs).
        workers: local processes at a time without Ray (1: in this process).
    """

    def __init__(self, address: str | None = None, use_ray: bool = True, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.ray = _import_ray() if use_ray else None
        if address is not None and self.ray is None:
            raise RuntimeError(
                "--address needs Ray: pip install 'ray[default]' (or drop --address)"
            )
        if self.ray is not None and workers > 1:
            print(
                f"note: Ray is installed, so it schedules the runs by CPUs and --workers "
                f"{workers} is not used (--no-ray for the local pool)",
                flush=True,
            )
        self.address, self.workers = address, workers

    def map(self, calls: list[tuple[Any, tuple, str, int]]) -> list[Any]:
        """Results of every call, in the order of ``calls``.

        The local pool starts them in the order given (put the slowest first); a
        failed call raises once the calls already started have ended.
        """
        if self.ray is not None:
            ray = self.ray
            started = not ray.is_initialized()
            ray.init(address=self.address, ignore_reinit_error=True)
            try:
                remote = ray.remote(_call)
                refs = [remote.options(num_cpus=c).remote(fn, args) for fn, args, _, c in calls]
                return ray.get(refs)
            finally:
                if started:  # leave a caller's own Ray session running
                    ray.shutdown()
        if self.workers == 1:
            results = []
            for i, (fn, args, label, _c) in enumerate(calls):
                print(f"[{i + 1}/{len(calls)}] {label}", flush=True)
                results.append(fn(*args))
            return results
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        out: list[Any] = [None] * len(calls)
        # spawn: no fork of a process that may hold MuJoCo / torch state
        with ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(fn, *args): i for i, (fn, args, _l, _c) in enumerate(calls)}
            for n, fut in enumerate(as_completed(futures)):
                i = futures[fut]
                try:
                    out[i] = fut.result()
                except Exception:
                    print(f"failed: {calls[i][2]}; cancelling what has not started", flush=True)
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
                print(f"[{n + 1}/{len(calls)}] done: {calls[i][2]}", flush=True)
        return out


def _grid_calls(
    jobs: list[tuple], cpus: int
) -> tuple[list[tuple[Any, tuple, str, int]], list[int]]:
    """Engine calls for the grid jobs, slowest condition first, and the order they take."""
    order = sorted(range(len(jobs)), key=lambda i: (_JOB_ORDER.get(jobs[i][2], 9), i))
    calls = [(_job, jobs[i], f"{jobs[i][2]} seed {jobs[i][3]}", cpus) for i in order]
    return calls, order


def _unsort(results: list[Any], order: list[int]) -> list[Any]:
    """Undo `_grid_calls`' reordering: ``results[k]`` belongs to job ``order[k]``."""
    out: list[Any] = [None] * len(order)
    for r, i in zip(results, order, strict=True):
        out[i] = r
    return out


def run_grid(
    preset: Preset,
    out: Path,
    algo: str = "ppo",
    extra_overrides: list[str] | None = None,
    *,
    address: str | None = None,
    use_ray: bool = True,
    workers: int = 1,
) -> list[dict[str, Any]]:
    """Train and test every (condition, seed): Ray tasks if available, else local.

    Locally the jobs run one after another (``workers`` 1) or in a pool of
    ``workers`` processes, longest condition first; results come back in grid
    order (seed-major, then `FEEDBACKS`).
    """
    cfg = load_config(algo, _grid_overrides(preset, extra_overrides))
    engine = Engine(address, use_ray, workers)
    calls, order = _grid_calls(grid_jobs(preset, out, algo, extra_overrides), _ray_cpus(cfg))
    return _unsort(engine.map(calls), order)


def _zero_action_job(task: Any, episodes: int, pushes: int, path: str) -> list[dict[str, float]]:
    """The scripted walker's test rows, read back from ``path`` if made with the same task."""
    key = _jsonable({"task": dataclasses.asdict(task), "episodes": episodes, "pushes": pushes})
    file = Path(path)
    if file.is_file():
        try:
            doc = json.loads(file.read_text(encoding="utf-8"))
            saved = dict(doc.get("key", {}))
            saved["task"] = _with_new_defaults(saved.get("task"), task)
            if saved == key and _has_all_keys(doc):
                return doc["episodes"]
        except (OSError, json.JSONDecodeError, KeyError):
            pass
    rows = evaluate_policy_episodes(
        zero_policy, "none", task, episodes, TEST_SEED, pushes_per_episode=pushes
    )
    _write_json(file, {"key": key, "episodes": rows})
    return rows


def _video_job(run_dir: str, feedback: str, path: str, video_steps: int | None) -> str:
    """GIF of a run's selected policy on the first test seed; kept if already made of it."""
    from training.tools.play import record_video

    model = Path(run_dir) / "best_model.zip"
    key = {
        "run_dir": run_dir,
        "video_steps": video_steps,
        "model_mtime_ns": model.stat().st_mtime_ns,
    }
    gif, side = Path(path), Path(path).with_suffix(".json")
    if gif.is_file() and side.is_file():
        try:
            if json.loads(side.read_text(encoding="utf-8")) == key:
                return path
        except (OSError, json.JSONDecodeError):
            pass
    run = load_run(run_dir, "best")
    import torch

    torch.set_num_threads(run.config.torch_threads)
    record_video(
        run.policy(),
        feedback,
        run.config.task,
        gif,
        max_steps=video_steps,
        pushes_per_episode=run.config.eval.pushes_per_episode,
    )
    side.write_text(json.dumps(key), encoding="utf-8")
    return path


def _import_ray():
    try:
        import ray
    except ImportError:
        return None
    return ray


def _mean_std(values: list[float]) -> tuple[float, float]:
    v = np.array(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan")


def _fmt(mean: float, std: float, digits: int = 2, scale: float = 1.0) -> str:
    if not np.isfinite(mean):
        return "n/a"
    s = f"{mean * scale:.{digits}f}"
    return s + (f" +- {std * scale:.{digits}f}" if np.isfinite(std) else "")


TABLE_COLUMNS = (
    ("return", "test return", 1, 1.0),
    ("fell", "fall rate %", 1, 100.0),
    ("distance_m", "distance m", 3, 1.0),
    ("velocity_rmse_mps", "velocity RMSE m/s", 3, 1.0),
    ("est_corner_rmse_n", "estimator corner RMSE N", 1, 1.0),
    ("est_cop_rmse_ss_mm", "estimator CoP RMSE mm", 1, 1.0),
    ("est_corner_rmse_quiet_n", "estimator corner RMSE outside pushes and falls N", 1, 1.0),
)


def frames_per_s(result: dict[str, Any]) -> float:
    """A run's training env frames/s (its ``train_time.txt``, selection evaluations included)."""
    for line in result.get("train_time", "").splitlines():
        name, _, value = line.partition(" ")
        if name == "frames_per_s":
            return float(value)
    return float("nan")


def results_table(
    results: list[dict[str, Any]], baseline: dict[str, float], test_episodes: int, pushes: int
) -> str:
    """Markdown: per-condition mean +- std over seeds, the zero-action row, per-run rows."""
    head = (
        "| condition | seeds | "
        + " | ".join(c[1] for c in TABLE_COLUMNS)
        + " | seeds below zero-action fall rate | training frames/s |"
    )
    sep = "|---|---|" + "---|" * len(TABLE_COLUMNS) + "---|---|"
    lines = [
        f"Deterministic policies, {test_episodes} seeded test episodes each (seeds "
        f"{TEST_SEED}..{TEST_SEED + test_episodes - 1}, the same for every policy; "
        f"{pushes} push(es) each); "
        "mean +- sample std over training seeds.",
        "",
        head,
        sep,
    ]
    for fb in FEEDBACKS:
        runs = [r for r in results if r["feedback"] == fb]
        if not runs:
            continue
        cells = []
        for key, _name, digits, scale in TABLE_COLUMNS:
            cells.append(_fmt(*_mean_std([r["summary"][key] for r in runs]), digits, scale))
        better = sum(r["summary"]["fell"] < baseline["fell"] for r in runs)
        fps = _fmt(*_mean_std([frames_per_s(r) for r in runs]), 0)
        lines.append(
            f"| {fb} | {len(runs)} | " + " | ".join(cells) + f" | {better}/{len(runs)} | {fps} |"
        )
    cells = [_fmt(baseline[k], float("nan"), d, s) for k, _n, d, s in TABLE_COLUMNS]
    lines.append("| zero action (scripted walker) | - | " + " | ".join(cells) + " | - | - |")
    lines += ["", "| run | " + " | ".join(c[1] for c in TABLE_COLUMNS) + " |"]
    lines.append("|---|" + "---|" * len(TABLE_COLUMNS))
    for r in results:
        cells = [_fmt(r["summary"][k], float("nan"), d, s) for k, _n, d, s in TABLE_COLUMNS]
        lines.append(f"| {r['feedback']} s{r['seed']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def paired_table(results: list[dict[str, Any]], base_rows: list[dict[str, float]]) -> str:
    """Markdown: each condition against the scripted walker on the same test episodes.

    Per condition, over all its seeds' episodes: the mean change in fall rate and
    in return (policy minus zero action on the same seeded episode) with its
    standard error (episodes taken as independent: seed-to-seed spread is in the
    main table), and the discordant pairs (the policy fell where the walker did not
    / the walker fell where the policy did not).
    """
    base_fell = np.array([r["fell"] for r in base_rows], dtype=float)
    base_ret = np.array([r["return"] for r in base_rows], dtype=float)
    lines = [
        "Against the scripted walker, episode by episode (same seeds; mean +- standard error "
        "over all seeds' episodes):",
        "",
        "| condition | episodes | fall rate change, points | return change "
        "| policy fell, walker did not | walker fell, policy did not |",
        "|---|---|---|---|---|---|",
    ]
    for fb in FEEDBACKS:
        runs = [r for r in results if r["feedback"] == fb]
        if not runs:
            continue
        d_fell, d_ret = [], []
        for r in runs:
            eps = r["episodes"][: len(base_rows)]
            d_fell.append(np.array([e["fell"] for e in eps], dtype=float) - base_fell[: len(eps)])
            d_ret.append(np.array([e["return"] for e in eps], dtype=float) - base_ret[: len(eps)])
        df, dr = np.concatenate(d_fell), np.concatenate(d_ret)
        n = len(df)

        def se(x, n=n):
            return float(x.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")

        lines.append(
            f"| {fb} | {n} | {_fmt(df.mean(), se(df), 1, 100.0)} | {_fmt(dr.mean(), se(dr), 1)} "
            f"| {int(np.sum(df > 0))} | {int(np.sum(df < 0))} |"
        )
    return "\n".join(lines) + "\n"


def plot_curves(results: list[dict[str, Any]], path: Path) -> None:
    """Selection-evaluation return and fall rate vs training steps, one colour per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for colour, fb in zip(("C0", "C1", "C2"), FEEDBACKS, strict=True):
        for k, r in enumerate(r for r in results if r["feedback"] == fb):
            data = np.load(Path(r["run_dir"]) / "evaluations.npz")
            t = data["timesteps"]
            style = dict(color=colour, ls=("-", "--", ":", "-.")[k % 4], marker="os^v"[k % 4])
            label = f"{fb} s{r['seed']}"
            axes[0].plot(t, data["results"].mean(axis=1), label=label, **style)
            if "falls" in data:
                axes[1].plot(t, 100 * data["falls"].mean(axis=1), label=label, **style)
    axes[0].set(xlabel="training steps", ylabel="selection return", title="deterministic return")
    axes[1].set(xlabel="training steps", ylabel="fall rate %", title="selection fall rate")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def video_calls(
    results: list[dict[str, Any]], out: Path, video_steps: int | None
) -> list[tuple[Any, tuple, str, int]]:
    """One `_video_job` per condition: its best seed (highest mean test return)."""
    calls = []
    for fb in FEEDBACKS:
        runs = [r for r in results if r["feedback"] == fb]
        if runs:
            best = max(runs, key=lambda r: r["summary"]["return"])
            path = str(out / "videos" / f"{fb}.gif")
            args = (best["run_dir"], fb, path, video_steps)
            calls.append((_video_job, args, f"video {fb}", 1))
    return calls


def compare(
    preset: Preset,
    out: str | Path,
    algo: str = "ppo",
    extra_overrides: list[str] | None = None,
    *,
    address: str | None = None,
    use_ray: bool = True,
    workers: int = 1,
    command: str | None = None,
) -> Path:
    """Run the grid and write the report (module docstring); return the output folder."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "command.txt").write_text((command or _command_line()) + "\n", encoding="utf-8")
    t0 = time.perf_counter()
    cfg = load_config(algo, _grid_overrides(preset, extra_overrides))
    engine = Engine(address, use_ray, workers)
    calls, order = _grid_calls(grid_jobs(preset, out, algo, extra_overrides), _ray_cpus(cfg))
    # the scripted walker's test episodes need no training: they run beside the grid
    pushes = cfg.eval.pushes_per_episode
    zero = (cfg.task, preset.test_episodes, pushes, str(out / "zero_action.json"))
    done = engine.map([*calls, (_zero_action_job, zero, "zero action", 1)])
    results, base_rows = _unsort(done[:-1], order), done[-1]
    baseline = summarize(base_rows)
    table = results_table(results, baseline, preset.test_episodes, pushes)
    table += "\n" + paired_table(results, base_rows)
    (out / "results.md").write_text(table, encoding="utf-8")
    plot_curves(results, out / "curves.png")
    vcalls = video_calls(results, out, preset.video_steps)
    videos = {
        args[1]: path for (_f, args, _l, _c), path in zip(vcalls, engine.map(vcalls), strict=True)
    }
    doc = {
        "preset": dataclasses.asdict(preset),
        "algo": algo,
        "extra_overrides": extra_overrides or [],
        "episode_keys": list(EPISODE_KEYS),
        "zero_action": {"summary": baseline, "episodes": base_rows},
        "runs": results,
        "videos": videos,
        "wall_s": time.perf_counter() - t0,
    }
    with open(out / "results.json", "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=2)
    print(table)
    print(f"report in {out} ({doc['wall_s']:.0f} s)")
    return out


def _command_line() -> str:
    return "python -m training.compare " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m training.compare",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--preset", choices=sorted(PRESETS), default="quick")
    ap.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    ap.add_argument("--out", default=None, help="output folder (default out/compare-<preset>)")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="override the seeds")
    ap.add_argument("--steps", type=int, default=None, help="override the budget per run")
    ap.add_argument("--test-episodes", type=int, default=None)
    ap.add_argument("--video-steps", type=int, default=None)
    ap.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    ap.add_argument("--no-ray", action="store_true", help="run locally even with Ray")
    ap.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local runs at a time without Ray (default 1: one after another)",
    )
    ap.add_argument("overrides", nargs="*", metavar="key=value", help="dotted config keys")
    args = ap.parse_args(argv)
    preset = PRESETS[args.preset]
    changes: dict[str, Any] = {}
    if args.seeds is not None:
        changes["seeds"] = tuple(args.seeds)
    if args.steps is not None:
        changes["steps"] = args.steps
    if args.test_episodes is not None:
        changes["test_episodes"] = args.test_episodes
    if args.video_steps is not None:
        changes["video_steps"] = args.video_steps
    preset = dataclasses.replace(preset, **changes)
    if preset.steps < 1 or preset.test_episodes < 1 or not preset.seeds:
        raise SystemExit("--steps and --test-episodes must be >= 1 and --seeds non-empty")
    if args.workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {args.workers}")
    command = None
    if argv is not None:
        command = "python -m training.compare " + " ".join(shlex.quote(a) for a in argv)
    compare(
        preset,
        args.out or f"out/compare-{args.preset}",
        args.algo,
        list(args.overrides),
        address=args.address,
        use_ray=not args.no_ray,
        workers=args.workers,
        command=command,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
