"""Contact estimation through strong pushes (issue 13 item 5).

Truth: the simulator's contact states (a foot carrying > 1 N) on two scripted walks
with three 400 N pushes each (`estimator.tools.push_accuracy`), up to the fall. After a
push the feet leave the ground under load at unplanned times, and a swinging leg
braking its foot reads a load before touchdown: the windowed lift-off test and the
touchdown height gate (`ContactThresholds` defaults) keep agreement above the 99%
target on both walks, where the first rule of issue 13 (a run of 15 samples below
"off", no height gate) stays below it.
"""

import dataclasses

import pytest

from estimator import scaling
from estimator.tools.push_accuracy import evaluate_walk
from suralp_env import SuralpWalkEnv
from wrappers.suralp import suralp_robot

SEEDS = (7, 9)  # (measured: 98.85 / 98.87% with the first rule, 99.17 / 99.23% now)


@pytest.mark.slow
def test_pushed_walks_keep_contact_agreement_above_99_percent():
    robot = suralp_robot(SuralpWalkEnv())
    th = scaling.contact_thresholds(robot.weight_n, robot.foot_length_m)
    first = dataclasses.replace(th, off_leg_rule="run", on_max_height_m=None)
    for seed in SEEDS:
        now = evaluate_walk(seed, 400.0)
        before = evaluate_walk(seed, 400.0, contact_thresholds=first)
        assert now["samples_to_fall"] > 3000  # the walk lasts past its first push
        got = (now["agreement_to_fall"], before["agreement_to_fall"])
        assert got[0] >= 0.99 > got[1], (seed, got)
