"""The behaviour-cloning data set of `training.distil`: one file, built seed by seed.

A collect run (`training.tools.rl_distil collect`) records each walk's
(observation, residual) pairs (`training.distil.record_pairs`) into its own part
file as soon as the walk is done, so that a run cut short restarts where it
stopped (`Parts`); at the end the parts are joined into one `PairSet` file (numpy
``.npz``, no pickles) holding the samples and the per-walk records;
`collect_summary` counts those records (falls, rescues, the searches' cost and,
with the smallest-rescue teacher, the labels' rms before and after shrinking).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SETTINGS = ("preset", "segments", "segment_s", "cem", "base_params", "teacher", "shrink")
"""The collect settings two data sets must share to be fitted together."""
SETTING_DEFAULTS = {"teacher": "first", "shrink": None}
"""What a setting was in a data set that does not record it (collected before it existed:
the first survivor was the label)."""


def setting(meta: dict[str, Any], key: str) -> Any:
    """A collect setting of a data set's meta (`SETTING_DEFAULTS` if it is not recorded)."""
    return meta.get(key, SETTING_DEFAULTS.get(key))


@dataclass
class PairSet:
    """Recorded (observation, residual) pairs of many walks.

    Attributes:
        obs: (N, n) float32 actor observations (the task observation's ``columns``).
        res: (N, 4) float64 target residuals, task action units.
        seed: (N,) int64 the episode seed each sample comes from.
        rescue: (N,) bool, True for a sample of an oracle rescue (a walk (b) falls on),
            False for one of a walk (b) survives (target zero).
        columns: (n,) int64 task observation columns of ``obs``.
        meta: JSON-able description: the collect settings and one record per walk.
    """

    obs: np.ndarray
    res: np.ndarray
    seed: np.ndarray
    rescue: np.ndarray
    columns: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.obs)
        if (
            self.obs.ndim != 2
            or self.res.shape[:1] != (n,)
            or self.seed.shape != (n,)
            or (self.rescue.shape != (n,))
        ):
            raise ValueError(
                f"inconsistent pair set: obs {self.obs.shape}, res {self.res.shape}, "
                f"seed {self.seed.shape}, rescue {self.rescue.shape}"
            )

    def __len__(self) -> int:
        return len(self.obs)

    def held_out(self, every: int) -> np.ndarray:
        """(N,) bool: the samples of every ``every``-th walk (by sorted seed, the first
        included): a split by walk, so no held-out sample has a neighbour in training."""
        if every < 2:
            raise ValueError(f"every must be >= 2 (1 would hold out every walk), got {every}")
        return np.isin(self.seed, np.unique(self.seed)[::every])

    def weights(self, rescue_weight: float) -> np.ndarray:
        """(N,) loss weights: ``rescue_weight`` for rescue samples, 1 for the others."""
        if not (np.isfinite(rescue_weight) and rescue_weight > 0):
            raise ValueError(f"rescue_weight must be finite and > 0, got {rescue_weight}")
        return np.where(self.rescue, float(rescue_weight), 1.0)

    @classmethod
    def concat(cls, sets: list[PairSet]) -> PairSet:
        """One set of several collect runs' sets, with the same columns and settings (the
        ``SETTINGS`` of their meta) and disjoint seeds; ValueError naming what differs."""
        if not sets:
            raise ValueError("no data set given")
        first = sets[0]
        for other in sets[1:]:
            if not np.array_equal(other.columns, first.columns):
                raise ValueError("the data sets read different observation columns")
            diff = [k for k in SETTINGS if setting(other.meta, k) != setting(first.meta, k)]
            if diff:
                raise ValueError(f"the data sets were collected with other settings: {diff}")
        seeds = [np.unique(d.seed) for d in sets]
        if len(np.unique(np.concatenate(seeds))) != sum(len(s) for s in seeds):
            raise ValueError("the data sets share walks (a seed in two of them)")
        meta = {k: setting(first.meta, k) for k in SETTINGS}
        meta["parts"] = [{k: v for k, v in d.meta.items() if k != "walks"} for d in sets]
        meta["walks"] = [w for d in sets for w in d.meta.get("walks", [])]
        return cls(*(np.concatenate([getattr(d, k) for d in sets]) for k in
                     ("obs", "res", "seed", "rescue")), first.columns, meta)  # fmt: skip

    def save(self, path: Path) -> None:
        """Write the set to ``path`` (``.npz``) atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, obs=self.obs, res=self.res, seed=self.seed, rescue=self.rescue,
                 columns=self.columns, meta=np.array(json.dumps(self.meta)))  # fmt: skip
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> PairSet:
        """A set written by `save`; ValueError naming the file if it is not one."""
        try:
            with np.load(Path(path), allow_pickle=False) as d:
                return cls(d["obs"], d["res"], d["seed"], d["rescue"], d["columns"],
                           json.loads(str(d["meta"])))  # fmt: skip
        except (KeyError, ValueError, OSError, json.JSONDecodeError) as exc:
            if isinstance(exc, FileNotFoundError):
                raise
            raise ValueError(f"{path} is not a distillation data set ({exc!r})") from None


class Parts:
    """The per-walk part files of a collect run, in ``<out>.parts/``.

    ``config.json`` there holds the run's settings: a restart with other settings is
    refused rather than mixing two runs' walks.
    """

    def __init__(self, out: Path, config: dict[str, Any]) -> None:
        self.dir = Path(str(out) + ".parts")
        self.dir.mkdir(parents=True, exist_ok=True)
        cfg = self.dir / "config.json"
        want = json.loads(json.dumps(config))
        if cfg.exists():
            have = json.loads(cfg.read_text())
            if have != want:
                diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
                raise ValueError(
                    f"{self.dir} holds a collect run with other settings ({', '.join(diff)}); "
                    "remove it or use another --out"
                )
        else:
            cfg.write_text(json.dumps(want, indent=1))

    def path(self, seed: int) -> Path:
        return self.dir / f"{seed}.npz"

    def done(self) -> set[int]:
        """Seeds whose part is written."""
        return {int(p.stem) for p in self.dir.glob("*.npz") if p.stem.isdigit()}

    def write(self, seed: int, obs: np.ndarray, res: np.ndarray, row: dict[str, Any]) -> None:
        """One walk's samples ((T, n) float32, (T, 4)) and record, atomically."""
        tmp = self.dir / f"{seed}.tmp.npz"
        np.savez(tmp, obs=obs, res=res, row=np.array(json.dumps(row)))
        os.replace(tmp, self.path(seed))

    def join(self, seeds: list[int], columns: np.ndarray, meta: dict[str, Any]) -> PairSet:
        """The set of ``seeds``' parts (every one must be written), in seed order."""
        missing = sorted(set(seeds) - self.done())
        if missing:
            raise ValueError(f"{len(missing)} walks not collected yet, e.g. seed {missing[0]}")
        obs, res, seed, rescue, rows = [], [], [], [], []
        for s in seeds:
            with np.load(self.path(s), allow_pickle=False) as d:
                row = json.loads(str(d["row"]))
                obs.append(d["obs"])
                res.append(d["res"])
            n = len(obs[-1])
            seed.append(np.full(n, s, dtype=np.int64))
            rescue.append(np.full(n, bool(row["fell"])))
            rows.append(row)
        cols = np.asarray(columns, dtype=np.int64)
        return PairSet(
            np.concatenate(obs).astype(np.float32).reshape(-1, cols.size),
            np.concatenate(res).reshape(-1, 4),
            np.concatenate(seed),
            np.concatenate(rescue),
            cols,
            {**meta, "walks": rows},
        )


def collect_summary(rows: list[dict]) -> dict:
    """Counts of a collect run and the search's cost per expert query (one search)."""
    fell = [r for r in rows if r["fell"]]
    searches = [r["search"] for r in fell if "search" in r]
    rescued = [s for s in searches if s["rescued"]]
    out = {"walks": len(rows), "falls": len(fell), "rescued": len(rescued),
           "rescue_samples": int(sum(r["samples"] for r in fell)),
           "zero_samples": int(sum(r["samples"] for r in rows if not r["fell"]))}  # fmt: skip
    if searches:
        cpu = np.array([s["cpu_s"] for s in searches])
        roll = np.array([s["rollouts"] for s in searches])
        out["search_cpu_s"] = {"mean": float(cpu.mean()), "median": float(np.median(cpu)),
                               "min": float(cpu.min()), "max": float(cpu.max()),
                               "total": float(cpu.sum())}  # fmt: skip
        out["search_rollouts"] = {"mean": float(roll.mean()), "total": int(roll.sum())}
        out["cpu_s_per_rollout"] = float(cpu.sum() / max(int(roll.sum()), 1))
        if rescued:
            out["search_cpu_s_rescued_mean"] = float(np.mean([s["cpu_s"] for s in rescued]))
            out["label_rms_first"] = _spread([s["rms"] for s in rescued if "rms" in s])
    shrunk = [r["shrink"] for r in fell if "shrink" in r]
    if shrunk:  # the smallest teacher: its labels and what shrinking cost
        out["label_rms_smallest"] = _spread([s["rms"] for s in shrunk])
        out["shrink_alpha"] = _spread([s["alpha"] for s in shrunk])
        out["shrink_rollouts"] = _spread([s["rollouts"] for s in shrunk])
        out["shrink_cpu_s"] = _spread([s["cpu_s"] for s in shrunk])
        out["shrink_improved_by_cem"] = sum(
            s["rms"] < s["alpha"] * s["rms_found"] - 1e-12 for s in shrunk
        )
    return out


def _spread(x: list[float]) -> dict:
    """Mean, median, min, max, total and pooled rms (sqrt of the mean square) of values."""
    a = np.asarray(x, dtype=np.float64)
    if not a.size:
        return {"n": 0}
    return {"n": int(a.size), "mean": float(a.mean()), "median": float(np.median(a)),
            "min": float(a.min()), "max": float(a.max()), "total": float(a.sum()),
            "pooled_rms": float(np.sqrt((a**2).mean()))}  # fmt: skip
