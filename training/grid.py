"""The condition x seed grid: presets, its jobs, and running them through an `Engine`.

Every (condition, seed) of a `Preset` is one `GridJob`: train it with
`training.train.train` (the same config, budget and seeds for all three
conditions), then test its selected checkpoint (``best_model.zip``)
deterministically on the same seeded test episodes. `run_grid` runs the jobs
(Ray tasks, a local pool, or in turn: `training.engine`), slowest condition
first, and returns the results in grid order; `execute_grid` does the same with
other calls beside the grid (the comparison's scripted-walker episodes), so
`training.tools.compare` and the tests take one path.

A finished job is read back instead of redone (`training.resume`): its run
folder's ``test_eval.json`` made from the same config, feedback and seed; with
another number of test episodes, or lacking some of today's episode keys, only
the test runs again.

On a Ray cluster every node writes the run folders at the path it is given:
``--out`` must be a folder every node sees at the same path (a shared
filesystem); a result whose folder is missing here is reported, not skipped.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from suralp_env.cli import command_line
from training.config import FEEDBACKS, TrainConfig, load_config
from training.engine import Call, Engine, EngineError
from training.envs import TEST_SEED
from training.evaluation import evaluate_policy_episodes, summarize
from training.policy import load_run
from training.resume import finished_result, has_all_keys, write_json


@dataclass(frozen=True)
class Preset:
    """A comparison's size.

    Attributes:
        seeds: training seeds (each condition uses all of them).
        steps: training budget per run, env steps.
        overrides: config overrides applied to every run.
        test_episodes: seeded test episodes per policy (fall rate, distance, RMSE).
        video_steps: cap on the video episode's length, control steps (None: the whole
            episode).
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

JOB_ORDER = {"estimated": 0, "sensed": 1, "none": 2}
"""Start order of the conditions, slowest first, so that a pool's last job is a short one."""


@dataclass(frozen=True)
class GridJob:
    """One (condition, seed) of the grid: what to train, where, and how much to test.

    Attributes:
        algo: ``"ppo"`` or ``"sac"``.
        overrides: every config override of the run (the preset's, its budget, the
            caller's), in order.
        feedback: the feedback condition (`training.config.FEEDBACKS`).
        seed: the training seed.
        run_dir: the run folder.
        test_episodes: seeded test episodes of the selected checkpoint.
    """

    algo: str
    overrides: tuple[str, ...]
    feedback: str
    seed: int
    run_dir: str
    test_episodes: int

    @property
    def label(self) -> str:
        """How logs name the job: ``"<feedback> seed <seed>"``."""
        return f"{self.feedback} seed {self.seed}"

    @property
    def command(self) -> str:
        """The `training.tools.train` command that trains this run alone."""
        argv = ["--algo", self.algo, "--feedback", self.feedback, "--seed", str(self.seed)]
        return command_line("training.tools.train", [*argv, "--run-dir", self.run_dir,
                                                      *self.overrides])  # fmt: skip

    def config(self) -> TrainConfig:
        """The run's resolved config."""
        return load_config(self.algo, list(self.overrides))


def grid_overrides(preset: Preset, extra_overrides: Sequence[str] | None = None) -> list[str]:
    """Every run's config overrides: the preset's, its budget, then the caller's."""
    return [*preset.overrides, f"n_timesteps={preset.steps}", *(extra_overrides or [])]


def grid_jobs(
    preset: Preset, out: Path, algo: str = "ppo", extra_overrides: Sequence[str] | None = None
) -> list[GridJob]:
    """Every (condition, seed) of the grid, seed-major then `FEEDBACKS`.

    Raises:
        training.config.ConfigError: a bad override (before anything runs).
    """
    overrides = tuple(grid_overrides(preset, extra_overrides))
    load_config(algo, list(overrides))  # fail fast on a bad key, before any training
    return [
        GridJob(
            algo,
            overrides,
            fb,
            seed,
            str(Path(out) / "runs" / f"{algo}-{fb}-s{seed}"),
            preset.test_episodes,
        )  # fmt: skip
        for seed in preset.seeds
        for fb in FEEDBACKS
    ]


def run_job(job: GridJob) -> dict[str, Any]:
    """Train one (condition, seed) and test its selected checkpoint on the test seeds.

    A finished run (its ``test_eval.json`` made from the same config, feedback,
    seed and test episodes) is read back instead. A trained run whose test had
    another number of episodes, or lacks some of today's episode keys (made by
    older code), keeps its policy: only its test episodes run again.

    Returns:
        The run's result (also written to ``<run_dir>/test_eval.json``): feedback,
        seed, test episodes, config, run folder, ``summary`` (means of the episode
        rows), ``episodes`` (the rows), test wall time and ``train_time``.
    """
    import torch

    from training.train import train

    cfg = job.config()
    # as in training: more intra-op threads than cores slow each policy call ~4x
    torch.set_num_threads(cfg.torch_threads)
    done = finished_result(job.run_dir, cfg, job.feedback, job.seed)
    if done is not None and done.get("test_episodes") == job.test_episodes and has_all_keys(done):
        print(f"{job.label}: finished before, read from {job.run_dir}", flush=True)
        return done
    if done is None:
        # a test_eval.json of other settings must not outlive the run it described
        (Path(job.run_dir) / "test_eval.json").unlink(missing_ok=True)
        train(cfg, job.feedback, job.seed, job.run_dir, command=job.command, progress_bar=False)
    else:
        print(f"{job.label}: trained before, testing again", flush=True)
    run = load_run(job.run_dir, "best")
    t0 = time.perf_counter()
    rows = evaluate_policy_episodes(
        run.policy(),
        job.feedback,
        cfg.task,
        job.test_episodes,
        TEST_SEED,
        pushes_per_episode=cfg.eval.pushes_per_episode,
    )
    out = {
        "feedback": job.feedback,
        "seed": job.seed,
        "test_episodes": job.test_episodes,
        "config": dataclasses.asdict(cfg),
        "run_dir": job.run_dir,
        "summary": summarize(rows),
        "episodes": rows,
        "test_eval_wall_s": time.perf_counter() - t0,
        "train_time": (Path(job.run_dir) / "train_time.txt").read_text(encoding="utf-8"),
    }
    write_json(Path(job.run_dir) / "test_eval.json", out)
    return out


def ray_cpus(cfg: TrainConfig) -> int:
    """CPUs one run occupies: one per env with SubprocVecEnv, the shared-memory vec env
    (up to one process per core) or "auto" (which may pick it); else one."""
    return cfg.n_envs if cfg.vec_env in ("subproc", "shm", "auto") else 1


@dataclass
class GridOutcome:
    """What `execute_grid` returns.

    Attributes:
        runs: every job's `run_job` result, in grid order (seed-major, then `FEEDBACKS`).
        beside: the results of the calls run beside the grid, in their order.
    """

    runs: list[dict[str, Any]]
    beside: list[Any]


def execute_grid(
    jobs: Sequence[GridJob], engine: Engine, beside: Sequence[Call] = ()
) -> GridOutcome:
    """Run the grid's jobs (slowest condition first) and ``beside`` through ``engine``.

    Raises:
        EngineError: on a Ray cluster, a run folder that this machine does not see
            (``--out`` is not on a filesystem shared by the nodes).
    """
    order = sorted(range(len(jobs)), key=lambda i: (JOB_ORDER.get(jobs[i].feedback, 9), i))
    cpus = ray_cpus(jobs[0].config()) if jobs else 1
    calls = [Call(run_job, (jobs[i],), jobs[i].label, cpus) for i in order]
    done = engine.map([*calls, *beside], what="grid")
    runs: list[Any] = [None] * len(jobs)
    for result, i in zip(done[: len(calls)], order, strict=True):
        runs[i] = result
    for r in runs:
        if not (Path(r["run_dir"]) / "best_model.zip").is_file():
            raise EngineError(
                f"{r['run_dir']} was written on another node and is not visible here: on a "
                "cluster, --out must be a folder every node sees at the same path"
            )
    return GridOutcome(runs, list(done[len(calls) :]))


def run_grid(
    preset: Preset,
    out: Path,
    algo: str = "ppo",
    extra_overrides: Sequence[str] | None = None,
    *,
    address: str | None = None,
    use_ray: bool = True,
    workers: int = 1,
) -> list[dict[str, Any]]:
    """Train and test every (condition, seed): Ray tasks if available, else local.

    Locally the jobs run one after another (``workers`` 1) or in a pool of
    ``workers`` processes, longest condition first; results come back in grid
    order (seed-major, then `FEEDBACKS`). `execute_grid` with a new `Engine`.
    """
    engine = Engine(address, use_ray, workers)
    return execute_grid(grid_jobs(preset, out, algo, extra_overrides), engine).runs
