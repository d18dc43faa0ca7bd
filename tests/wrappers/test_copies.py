"""Pickled and deep-copied envs continue bit-identically to their originals.

Every env id and wrapper, forked mid-episode (in the double support after the
first step, so both of the estimator's QP patterns exist at the fork and are used
after it) and before the first reset, as Gymnasium's own env tests do. The truth
here is the original env itself: same state, same actions, so every later
observation, reward and info value must be the same bits.
"""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from env_copies import array_aliases, fork_and_compare

import suralp_env
import wrappers
from wrappers import (
    EstimatedForceObservation,
    FaultTolerantForceObservation,
    ForceSensorModel,
    SensorFault,
    SensorForceObservation,
)

WARMUP, STEPS = 125, 30  # fork at 1.25 s (double support), compare to 1.55 s (single)
RANDOM_TASK = dict(
    friction_range=(0.7, 1.0),
    payload_mass_range_kg=(0.0, 5.0),
    push_force_range_n=(50.0, 100.0),
    push_interval_s=(0.3, 0.6),
    sensor_noise=suralp_env.SensorNoise.realistic(),
)
"""Every random draw of the env (friction, payload, pushes, IMU/encoder noise)."""

FAULTS = ForceSensorModel.realistic(
    faults=(SensorFault("drift", 1, 0.8, 60.0), SensorFault("frozen", 6, 1.3)),
    random_fault_rate_per_min=20.0,
)


def _fault_tolerant():
    env = gym.make("SuralpWalk-v0", **RANDOM_TASK)
    return FaultTolerantForceObservation(env, FAULTS, "paper", include_contact=True)


FACTORIES = {
    "bare": lambda: gym.make("SuralpWalk-v0", **RANDOM_TASK),
    "bare-effort-obs": lambda: gym.make("SuralpWalk-v0", observe_joint_effort=True),
    **{
        f"estimated-{p}": (
            lambda p=p: gym.make(
                wrappers.FEEDBACK_IDS["estimated"], estimator_config=p, **RANDOM_TASK
            )
        )
        for p in ("paper", "full-dynamics", "effort-aware")
    },
    "estimated-raw-qp2": lambda: EstimatedForceObservation(
        gym.make("SuralpWalk-v0"), "paper", smoothed=False, include_contact=True
    ),
    "sensed-realistic-faults": lambda: gym.make(
        wrappers.FEEDBACK_IDS["sensed"], sensor_model=FAULTS, **RANDOM_TASK
    ),
    "sensed-ideal": lambda: SensorForceObservation(gym.make("SuralpWalk-v0"), ForceSensorModel()),
    "fault-tolerant": _fault_tolerant,
}


@pytest.mark.slow
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("name", list(FACTORIES))
def test_forked_env_continues_bit_identically(name, how):
    env = FACTORIES[name]()
    other, first_diff, compared = fork_and_compare(env, how, WARMUP, STEPS)
    assert first_diff is None, f"{name}: the {how}d copy differs from step {first_diff}"
    assert compared == STEPS
    # the copy keeps the original's views (an orphaned view is how a copy diverges)
    assert array_aliases(other) == array_aliases(env)


@pytest.mark.parametrize("name", ["bare", "estimated-paper", "sensed-realistic-faults"])
def test_env_pickled_before_reset_matches_like_gymnasiums_test(name):
    env = FACTORIES[name]()
    _, first_diff, compared = fork_and_compare(env, "fresh", 0, 20)
    assert first_diff is None and compared == 20


def test_estimator_views_are_seen_and_kept_by_a_copy():
    """The alias check above is not vacuous: it sees the estimator's views."""
    env = FACTORIES["estimated-full-dynamics"]()
    env.reset(seed=0)
    aliases = array_aliases(env)
    names = {tuple(p.rsplit(".", 1)[-1] for p in pair) for pair in aliases}
    for view, base in (
        ("_force3", "_target"),
        ("_com", "subtree_com"),
        ("_qfrc", "qfrc_inverse"),
    ):
        assert (view, base) in names or (base, view) in names
    assert array_aliases(copy.deepcopy(env)) == aliases


def test_rendering_env_copies_and_renders_the_same_frame():
    env = gym.make("SuralpWalkSensedForces-v0", render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros(12, dtype=np.float32))
    frame = env.render()  # the original now holds a GL context
    for copy_ in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        np.testing.assert_array_equal(copy_.render(), frame)
        copy_.close()
    assert frame.std() > 0  # a scene, not a blank image
    env.close()
