"""Every Python block of the README and of docs/ runs as written.

Each fenced ```python block is executed on its own, in a fresh namespace, from a
temporary working directory, in the order it appears (blocks of one file do not
share names: each must stand alone). Signature summaries that are not meant to
run are fenced as ```text instead.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```python\n(.*?)^```", re.M | re.S)


def python_blocks() -> list[tuple[str, int, str]]:
    """(file relative to the repo, line of the fence, code) of every python block."""
    blocks = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for m in FENCE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            blocks.append((str(path.relative_to(ROOT)), line, m.group(1)))
    return blocks


BLOCKS = python_blocks()


def test_the_readme_has_python_examples():
    assert sum(f == "README.md" for f, _, _ in BLOCKS) >= 3


@pytest.mark.parametrize(("doc", "line", "code"), BLOCKS, ids=[f"{f}:{n}" for f, n, _ in BLOCKS])
def test_block_runs_as_written(doc: str, line: int, code: str, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    compiled = compile(code, f"{doc}:{line}", "exec")
    exec(compiled, {"__name__": "__docs_example__"})  # noqa: S102 - the docs' own code
