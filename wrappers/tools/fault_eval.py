"""Force-sensor fault detection over seeded walks with injected faults.

    python -m wrappers.tools.fault_eval --episodes 80 [--preset paper] [--seed0 0]
        [--clean-share 0.25] [--out out/fault_detection.md]

Each episode is one scripted 10.1 s walk (`SuralpWalk-v0`, realistic IMU and
encoder noise, env seed = seed0 + episode) through `FaultTolerantForceObservation`
with realistic corner sensors (`ForceSensorModel.realistic()`) and, in a share
``1 - clean_share`` of the episodes, one injected fault whose kind, magnitude,
corner and start time (uniform in [1, 8] s) come from ``numpy.random.default_rng
(seed0 + episode)``. Writes a markdown table (and a .json of the rows beside it):
per fault kind the detection rate (the faulty corner flagged after the start),
median and max detection delay, the share whose first flag after the start is
the faulty corner, the share with the right kind guess; and false alarms per
minute over fault-free time (clean episodes plus the time before each fault).
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
from tqdm import tqdm

import suralp_env
from estimator import EstimatorConfig
from suralp_env.cli import command_line, fraction, parser, positive_int, user_errors
from suralp_env.sensors import SensorNoise
from wrappers.fault_tolerant import FaultTolerantForceObservation
from wrappers.faults import FAULT_KINDS
from wrappers.sensed import ForceSensorModel, SensorFault

MAGNITUDES = {
    "offset": (-100.0, -60.0, -30.0, 30.0, 60.0, 100.0),
    "drift": (-40.0, -20.0, -10.0, 10.0, 20.0, 40.0),
    "frozen": (0.0,),
    "dropout": (0.0,),
}
"""Fault magnitudes drawn from: N for offsets, N/s for drifts."""

START_RANGE_S = (1.0, 8.0)


def draw_fault(rng: np.random.Generator, clean_share: float) -> SensorFault | None:
    """One episode's fault (None: fault-free), from ``rng``."""
    if rng.uniform() < clean_share:
        return None
    kind = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
    mags = MAGNITUDES[kind]
    return SensorFault(
        kind,
        int(rng.integers(8)),
        float(rng.uniform(*START_RANGE_S)),
        float(mags[int(rng.integers(len(mags)))]),
    )


def run_episode(seed: int, fault: SensorFault | None, preset: str = "paper") -> dict:
    """Walk one seeded episode with ``fault``; return its flags and their times."""
    env = suralp_env.SuralpWalkEnv(sensor_noise=SensorNoise.realistic())
    model = ForceSensorModel.realistic(faults=() if fault is None else (fault,))
    env = FaultTolerantForceObservation(env, model, preset)
    env.reset(seed=seed)
    info: dict = {}
    zero = np.zeros(12, dtype=np.float32)
    for _ in range(suralp_env.PAPER_WALK_STEPS):
        _, _, term, trunc, info = env.step(zero)
        if term or trunc:
            break
    env.close()
    return {
        "seed": seed,
        "fault": None if fault is None else fault.__dict__,
        "duration_s": float(info.get("time_s", 0.0)),
        "fell": bool(info.get("fell", False)),
        "flags": np.flatnonzero(info.get("fault_flags", np.zeros(8, bool))).tolist(),
        "kinds": info.get("fault_kinds", [None] * 8),
        "detected_at_s": [
            None if not np.isfinite(x) else float(x)
            for x in info.get("fault_detected_at_s", np.full(8, np.nan))
        ],
    }


def summarise(rows: list[dict]) -> tuple[list[dict], dict]:
    """Per-kind (and per kind x magnitude) figures, and the false-alarm rate."""
    unit = ("offset", "drift")
    fa, fa_time = 0, 0.0
    per: dict[tuple, list] = {}
    for r in rows:
        f = r["fault"]
        times = {c: r["detected_at_s"][c] for c in r["flags"]}
        start = r["duration_s"] if f is None else f["start_s"]
        fa += sum(1 for t in times.values() if t < start)
        fa_time += min(start, r["duration_s"])
        if f is None:
            continue
        after = sorted((t, c) for c, t in times.items() if t >= f["start_s"])
        hit = f["corner"] in times and times[f["corner"]] >= f["start_s"]
        out = {
            "hit": hit,
            "delay": times[f["corner"]] - f["start_s"] if hit else None,
            "isolated": bool(after) and after[0][1] == f["corner"],
            "kind_ok": hit and r["kinds"][f["corner"]] == f["kind"],
        }
        keys = [(f["kind"],)] + ([(f["kind"], f["magnitude"])] if f["kind"] in unit else [])
        for key in keys:
            per.setdefault(key, []).append(out)
    table = []
    for key in sorted(per, key=lambda k: (FAULT_KINDS.index(k[0]), len(k), k[1:])):
        o = per[key]
        d = [x["delay"] for x in o if x["hit"]]
        table.append(
            {
                "kind": key[0],
                "magnitude": key[1] if len(key) > 1 else None,
                "n": len(o),
                "detected": float(np.mean([x["hit"] for x in o])),
                "median_delay_s": float(np.median(d)) if d else None,
                "max_delay_s": float(np.max(d)) if d else None,
                "isolated": float(np.mean([x["isolated"] for x in o])),
                "kind_correct": float(np.mean([x["kind_ok"] for x in o])),
            }
        )
    return table, {
        "false_alarms": fa,
        "fault_free_min": fa_time / 60.0,
        "per_min": fa / (fa_time / 60.0) if fa_time else float("nan"),
        "clean_episodes": sum(r["fault"] is None for r in rows),
    }


def markdown(table: list[dict], fa: dict, command: str, seconds: float) -> str:
    """The results page."""

    def fmt(x, spec="{:.2f}"):
        return "-" if x is None else spec.format(x)

    unit = {"offset": " N", "drift": " N/s"}
    lines = [
        "# Force-sensor fault detection: measured",
        "",
        f"Command: `{command}`",
        "",
        f"Wall time {seconds:.0f} s. Method and thresholds: `docs/faults.md`.",
        "",
        "| fault | n | detected | median delay [s] | max delay [s] | right corner first"
        " | right kind |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in table:
        name = (
            row["kind"]
            if row["magnitude"] is None
            else (f"&nbsp;&nbsp;{row['kind']} {row['magnitude']:+g}{unit.get(row['kind'], '')}")
        )
        if row["magnitude"] is None:
            name = f"**{name}**"
        lines.append(
            f"| {name} | {row['n']} | {row['detected']:.0%} | "
            f"{fmt(row['median_delay_s'])} | {fmt(row['max_delay_s'])} | "
            f"{row['isolated']:.0%} | {row['kind_correct']:.0%} |"
        )
    lines += [
        "",
        f"False alarms: {fa['false_alarms']} in {fa['fault_free_min']:.1f} min of "
        f"fault-free walking ({fa['clean_episodes']} clean episodes plus the time before"
        f" each fault): **{fa['per_min']:.3f} per minute**.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = parser("wrappers.tools.fault_eval", __doc__)
    ap.add_argument("--episodes", type=positive_int, default=80, help="seeded walks")
    ap.add_argument("--preset", default="paper", help="estimator preset the monitor uses")
    ap.add_argument("--seed0", type=int, default=0, help="first episode seed")
    ap.add_argument(
        "--clean-share", type=fraction, default=0.25, help="share of episodes without a fault"
    )
    ap.add_argument(
        "--out",
        default="out/fault_detection.md",
        help="markdown table (+ .json); docs/results/fault_detection.md: the committed one",
    )
    a = ap.parse_args(argv)
    with user_errors(ap):
        EstimatorConfig.preset(a.preset)
    t0 = time.time()
    rows = []
    for ep in tqdm(range(a.episodes), desc="episodes", unit="ep"):
        seed = a.seed0 + ep
        fault = draw_fault(np.random.default_rng(seed), a.clean_share)
        rows.append(run_episode(seed, fault, a.preset))
        kinds = [rows[-1]["kinds"][c] for c in rows[-1]["flags"]]
        tqdm.write(f"{ep} {fault} -> {rows[-1]['flags']} {kinds}", file=sys.stderr)
    table, fa = summarise(rows)
    cmd = command_line("wrappers.tools.fault_eval", argv)
    text = markdown(table, fa, cmd, time.time() - t0)
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w") as f:
        f.write(text)
    with open(os.path.splitext(a.out)[0] + ".json", "w") as f:
        json.dump({"table": table, "false_alarms": fa, "episodes": rows}, f, indent=1)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
