"""What a stopped comparison reads back instead of redoing: runs, the walker's rows, videos.

Every result file is written atomically (`write_json`: a stopped process leaves
the old file or the new one, never half of one) and carries the key it was made
from, so it is reused only for the same work:

- a run folder's ``test_eval.json``: the config, feedback and seed of the run
  (`finished_result`); a config field added after the run was made counts as its
  default (`with_new_defaults`);
- ``zero_action.json``: the task, episode count and pushes (`zero_action_rows`);
- ``videos/<condition>.gif`` with its ``.json`` note: the run, its model file's
  modification time and the step cap (`video_of_run`).
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

from training.config import TaskConfig
from training.envs import TEST_SEED
from training.evaluation import EPISODE_KEYS, evaluate_policy_episodes
from training.policy import load_run, zero_policy


def write_json(path: Path, doc: Any) -> None:
    """Write ``doc`` as JSON atomically: a stopped process leaves the old file or the new."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    os.replace(tmp, path)


def jsonable(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples become lists): for comparisons."""
    return json.loads(json.dumps(value))


def has_all_keys(doc: dict[str, Any]) -> bool:
    """Every episode row of a saved result holds today's `EPISODE_KEYS`."""
    return all(set(EPISODE_KEYS) <= set(row) for row in doc.get("episodes", [{}]))


def with_new_defaults(saved: Any, obj: Any) -> Any:
    """A saved config (JSON) with each field it lacks set to that field's default.

    A field added after a run was made did not exist for it: the run behaved as
    the field's default does, so it matches a config that keeps the default.
    """
    if not dataclasses.is_dataclass(obj) or not isinstance(saved, dict):
        return saved
    out = dict(saved)
    for f in dataclasses.fields(obj):
        if f.name in out:
            out[f.name] = with_new_defaults(out[f.name], getattr(obj, f.name))
            continue
        if f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            continue
        value = dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
        out[f.name] = jsonable(value)
    return out


def finished_result(run_dir: str, cfg: Any, feedback: str, seed: int) -> dict[str, Any] | None:
    """The saved result of a run trained with this config, feedback and seed, or None.

    None also when the folder lacks ``best_model.zip`` or the file does not parse.
    """
    path = Path(run_dir) / "test_eval.json"
    if not path.is_file() or not (Path(run_dir) / "best_model.zip").is_file():
        return None
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, json.JSONDecodeError):
        return None
    want = jsonable(dataclasses.asdict(cfg))
    same = (
        doc.get("feedback") == feedback
        and doc.get("seed") == seed
        and with_new_defaults(doc.get("config"), cfg) == want
    )
    if not same:
        return None
    doc["run_dir"] = run_dir  # where it is now (the folder may have moved)
    return doc


def zero_action_rows(
    task: TaskConfig, episodes: int, pushes: int, path: str
) -> list[dict[str, float]]:
    """The scripted walker's test rows, read back from ``path`` if made with the same task.

    Otherwise the ``episodes`` test episodes (``pushes`` pushes each) run and are
    written to ``path``.
    """
    key = jsonable({"task": dataclasses.asdict(task), "episodes": episodes, "pushes": pushes})
    file = Path(path)
    if file.is_file():
        try:
            doc = json.loads(file.read_text(encoding="utf-8"))
            saved = dict(doc.get("key", {}))
            saved["task"] = with_new_defaults(saved.get("task"), task)
            if saved == key and has_all_keys(doc):
                return doc["episodes"]
        except (OSError, json.JSONDecodeError, KeyError):
            pass
    rows = evaluate_policy_episodes(
        zero_policy, "none", task, episodes, TEST_SEED, pushes_per_episode=pushes
    )
    write_json(file, {"key": key, "episodes": rows})
    return rows


def video_of_run(run_dir: str, feedback: str, path: str, video_steps: int | None) -> str:
    """GIF of a run's selected policy on the first test seed; kept if already made of it.

    Returns ``path``.
    """
    from training.video import record_video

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
    write_json(side, key)
    return path
