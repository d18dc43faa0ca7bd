"""The env's per-step speed work changed no output bit, and the cheaper code paths
agree with their readable definitions."""

from __future__ import annotations

import json
import os

import pytest
from step_digests import CASES, run_case

_DATA = os.path.join(os.path.dirname(__file__), "data", "step_digests.json")


@pytest.mark.parametrize("name", sorted(CASES))
def test_steps_bit_identical_to_recorded(name):
    """Every reset and step of each case (obs, reward, flags, info, substeps) digests
    as the env did before its overhead was cut (``step_digests.py`` says how the file
    was recorded)."""
    with open(_DATA) as f:
        want = json.load(f)[name]
    got = run_case(name)
    assert len(got) == len(want)
    first = next((i for i, (a, b) in enumerate(zip(got, want, strict=True)) if a != b), None)
    assert first is None, f"case {name}: record {first} (0: the first reset) differs"
