"""Shared fixtures: one scripted walk, recorded once per test session."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest


@pytest.fixture(scope="session")
def paper_walk():
    """The default scripted walk (zero action) recorded with `suralp_env.rollout`."""
    from suralp_env.rollout import record_walk

    return record_walk(seed=0)


@pytest.fixture
def rng():
    return np.random.default_rng(0)
