"""Step timing as an action (`training.timing`, `FootstepAnkleTask.plan_lead_s`)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from suralp_env import substeps
from training.experiment import ARM, PRESETS, make_arm_env
from training.timing import StepTimingTask

B = {"attitude_kp": 0.02, "kp": 0.5, "kd_s": 0.4}
# a push-free 1.2 s walk: the first swing (the right foot) starts at 0.5 s in the plan
CALM = dataclasses.replace(
    PRESETS["quick"], task_overrides=(("max_episode_steps", 120), ("pushes_per_episode", 0))
)


def _envs():
    env, ctrl = make_arm_env(ARM["imu-ankle"], CALM, B)
    return env, ctrl


def test_no_timing_action_is_the_task_bit_for_bit():
    env, ctrl = _envs()
    timed, ctrl_t = _envs()
    timed = StepTimingTask(timed)
    o, _ = env.reset(seed=3)
    ot, _ = timed.reset(seed=3)
    for _ in range(100):
        a = ctrl(o)
        at = np.append(ctrl_t(ot[:-1]), 0.0)
        np.testing.assert_array_equal(a, at[:4])
        o, r, *_ = env.step(a)
        ot, rt, _, _, info = timed.step(at)
        np.testing.assert_array_equal(o, ot[:-1])
        assert r == rt and ot[-1] == 0.0 and info["plan_lead_s"] == 0.0


def _lift_off_s(lead_rate: float) -> float:
    """Env time at which the simulated right foot first rises 5 mm off the floor."""
    env, ctrl = _envs()
    env = StepTimingTask(env)
    o, _ = env.reset(seed=3)
    z0 = None
    for _ in range(120):
        a = np.append(ctrl(o[:-1]), lead_rate)
        o, _, term, trunc, info = env.step(a)
        z = substeps(env)["truth"]["foot_pos"][:, 0, 2]
        z0 = z[0] if z0 is None else z0
        if (z > z0 + 0.005).any():
            return env.unwrapped.time_s
        assert not (term or trunc)
    raise AssertionError("the right foot never lifted")


def test_a_clock_run_ahead_lifts_the_swing_foot_earlier_in_the_simulation():
    """u = +1 from the start: the lead grows 5 ms per 10 ms step to its 0.2 s bound, so the
    plan's 0.5 s lift-off comes ~0.2 s early in the simulated foot's own height."""
    nominal = _lift_off_s(0.0)
    early = _lift_off_s(1.0)
    late = _lift_off_s(-1.0)
    assert early == pytest.approx(nominal - 0.2, abs=0.04)
    assert late == pytest.approx(nominal + 0.2, abs=0.04)


def test_the_lead_is_bounded_and_bad_actions_are_refused():
    env, _ = _envs()
    timed = StepTimingTask(env, rate_scale=0.5, max_lead_s=0.05)
    o, _ = timed.reset(seed=0)
    for _ in range(30):
        o, _, _, _, info = timed.step(np.array([0, 0, 0, 0, 1.0]))
    assert info["plan_lead_s"] == pytest.approx(0.05) and o[-1] == pytest.approx(0.05)
    assert timed.observation_structure["plan_lead"] == slice(o.size - 1, o.size)
    with pytest.raises(ValueError, match="shape"):
        timed.step(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        timed.step(np.array([0, 0, 0, 0, np.nan]))
    with pytest.raises(ValueError, match="rate_scale"):
        StepTimingTask(env, rate_scale=1.5)
    o, _ = timed.reset(seed=0)
    assert o[-1] == 0.0  # a reset starts on the plan's clock
    assert timed.unwrapped is env.unwrapped and o.size == env.observation_space.shape[0] + 1
