"""Keep a grid's finished runs as the small files its report needs; merge grids.

    python -m training.tools.rl_archive OUT DEST [--runs none-s0 sensed-s0]

Copies into ``DEST`` what `training.rl_report` reads, for every finished run of
``OUT`` (or ``--runs``): ``runs/<run>/{config.yml, done.json, curve.json}``, the
run's test chunks ``episodes/<run>/test-*.json``, controller (b)'s chunks
``episodes/imu-ankle/*.json`` and the grid's ``command.txt`` (appended). No model,
checkpoint or replay buffer: ~0.2 MB per run, small enough to commit. The report
then runs on ``DEST`` as on the grid (``rl_report DEST --runs ...``), and grids run
in different sessions, on machines that did not keep each other's folders, merge
into one ``DEST``: a run already there must be the same run (same config and
result), and (b)'s chunks must agree walk for walk, else the archive is refused.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from training.tools._cli import parser

RUN_FILES = ("config.yml", "done.json", "curve.json")


def _finished(out: Path) -> list[str]:
    return sorted(p.parent.name for p in (out / "runs").glob("*/done.json"))


def _same_file(a: Path, b: Path) -> bool:
    """Same content; for an episode chunk the same rows (its wall time may differ)."""
    if a.parent.parent.name == "episodes":
        rows = [json.dumps(json.loads(f.read_text())["rows"], sort_keys=True) for f in (a, b)]
        return rows[0] == rows[1]  # as text: NaN rows compare equal
    return a.read_bytes() == b.read_bytes()


def _entries(text: str) -> list[str]:
    """A ``command.txt``'s entries: a stamped command line with the lines (its commit)
    that follow it."""
    entries: list[str] = []
    for line in text.splitlines(keepends=True):
        if entries and line.startswith("commit "):
            entries[-1] += line
        else:
            entries.append(line)
    return entries


def _b_rows(path: Path) -> list:
    return [(r["seed"], bool(r["fell"])) for r in json.loads(path.read_text())["rows"]]


def _check_chunks(out: Path, name: str) -> int:
    """The run's test walks; refuses chunks a shorter policy of an extended run played."""
    steps = json.loads((out / "runs" / name / "done.json").read_text())["steps"]
    extended = any((out / "runs" / name).glob("done-*.json"))
    chunks = sorted((out / "episodes" / name).glob("test-*.json"))
    if not chunks:
        raise ValueError(f"{name} has no test chunks in {out / 'episodes'}: test it first")
    walks = 0
    for c in chunks:
        doc = json.loads(c.read_text())
        played = doc.get("policy_steps")
        if played != steps and not (played is None and not extended):
            raise ValueError(
                f"{c}: played by the policy of {played or 'an earlier'} steps, the run has "
                f"{steps}: not this run's walks"
            )
        walks += len(doc["rows"])
    return walks


def archive(out: Path, dest: Path, runs: list[str] | None = None) -> dict[str, int]:
    """Copy ``runs`` (default: every finished run of ``out``) into ``dest``; returns the
    runs copied with their test walks (a run already in ``dest`` identically is skipped).
    Every check runs before anything is copied, so a refused archive leaves ``dest`` as
    it was.

    Raises:
        ValueError: a run that is not finished or not tested, test chunks a shorter
            policy played, a run whose files differ from the same run in ``dest``, or
            (b) chunks that disagree with ``dest``'s.
    """
    names = _finished(out) if runs is None else runs
    b_dir = out / "episodes" / "imu-ankle"
    plan: dict[str, list[tuple[Path, Path]]] = {}
    walks: dict[str, int] = {}
    for name in names:
        if not (out / "runs" / name / "done.json").exists():
            raise ValueError(f"{out / 'runs' / name} is not a finished run (no done.json)")
        walks[name] = _check_chunks(out, name)
        pairs = [(out / "runs" / name / f, dest / "runs" / name / f) for f in RUN_FILES]
        pairs = [(a, b) for a, b in pairs if a.exists()]
        pairs += [
            (c, dest / "episodes" / name / c.name)
            for c in sorted((out / "episodes" / name).glob("test-*.json"))
        ]
        kept = [(a, b) for a, b in pairs if b.exists()]
        if not all(_same_file(a, b) for a, b in kept if b.name != "curve.json"):
            raise ValueError(f"{dest / 'runs' / name} holds another run of that name")
        if len(kept) < len(pairs):
            plan[name] = pairs
    b_pairs = [(c, dest / "episodes" / "imu-ankle" / c.name) for c in sorted(b_dir.glob("*.json"))]
    for src, there in b_pairs:
        if there.exists() and _b_rows(there) != _b_rows(src):
            raise ValueError(
                f"controller (b)'s {src.name} differs from {there}: not one experiment"
            )
    copies = [p for pairs in plan.values() for p in pairs]
    copies += [(a, b) for a, b in b_pairs if not b.exists()]
    for a, b in copies:
        b.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(a, b)
    commands = (out / "command.txt").read_text() if (out / "command.txt").exists() else ""
    kept_cmds = (dest / "command.txt").read_text() if (dest / "command.txt").exists() else ""
    # each grid invocation once: its stamped line with the commit line after it
    entries = [e for e in _entries(commands) if e not in _entries(kept_cmds)]
    if plan and entries:
        with (dest / "command.txt").open("a") as f:
            f.write("".join(entries))
    return {name: walks[name] for name in plan}


def main(argv: list[str] | None = None) -> int:
    ap = parser("training.tools.rl_archive", __doc__)
    ap.add_argument("out", type=Path, help="a grid's --out folder")
    ap.add_argument("dest", type=Path, help="the archive (created, or merged into)")
    ap.add_argument("--runs", nargs="+", default=None, help="default: every finished run")
    args = ap.parse_args(argv)
    try:
        copied = archive(args.out, args.dest, args.runs)
    except ValueError as err:
        ap.error(str(err))
    done = ", ".join(f"{n} ({w} test walks)" for n, w in copied.items()) or "nothing new"
    print(f"archived into {args.dest}: {done}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
