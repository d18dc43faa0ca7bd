"""Privileged probes (`training.probes`, `training.tools.rl_probe`)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from training.controllers import ImuAnkleStabiliser
from training.experiment import ARM, PRESETS, make_arm_env
from training.probes import StateProbe
from training.tools import rl_probe

B = {"attitude_kp": 0.02, "kp": 0.5, "kd_s": 0.4}


def _env():
    env, _ = make_arm_env(ARM["imu-ankle"], PRESETS["quick"], B)
    return env


def test_gain_zero_is_controller_b_step_for_step():
    env_b, env_p = _env(), _env()
    b = ImuAnkleStabiliser(env_b, kp=B["kp"], kd_s=B["kd_s"])
    p = StateProbe(env_p, "step-cp", 0.0, kp=B["kp"], kd_s=B["kd_s"])
    ob, _ = env_b.reset(seed=1_000_003)
    op, _ = env_p.reset(seed=1_000_003)
    p.reset()
    for _ in range(60):
        ab, ap = b(ob), p(op)
        np.testing.assert_array_equal(ab, ap)
        ob, *_ = env_b.step(ab)
        op, *_ = env_p.step(ap)
        np.testing.assert_array_equal(ob, op)


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_a_sideways_push_moves_the_step_probes_footstep_with_it(direction):
    """A 400 N push along +-y moves the true capture point along +-y: the probe's
    footstep (gain > 0) follows it, and its ankle offsets stay (b)'s."""
    env = _env()
    probe = StateProbe(env, "step-cp", 1.0, kp=B["kp"], kd_s=B["kd_s"])
    b = ImuAnkleStabiliser(env, kp=B["kp"], kd_s=B["kd_s"])
    obs, _ = env.reset(seed=5, options={"pushes": [(0.3, (0.0, 400.0 * direction, 0.0), 0.1)]})
    probe.reset()
    lateral = []
    for _ in range(50):
        a = probe(obs)
        np.testing.assert_array_equal(a[2:4], b(obs)[2:4])
        lateral.append(a[1])
        obs, _, terminated, _, _ = env.step(a)
        if terminated:
            break
    after = np.array(lateral[45 - 5 :])  # 0.1-0.2 s after the push ends (100 Hz steps)
    assert np.all(direction * after > 0.05), lateral


def test_bad_probe_arguments_are_named():
    env = _env()
    with pytest.raises(ValueError, match="rule must be one of"):
        StateProbe(env, "teleport", 1.0)
    with pytest.raises(ValueError, match="gain must be finite"):
        StateProbe(env, "ankle-cp", float("nan"))
    with pytest.raises(ValueError, match="RULE=G1"):
        rl_probe.parse_probe("step-cp:1")
    with pytest.raises(ValueError, match="gains must be numbers"):
        rl_probe.parse_probe("step-cp=a")
    assert rl_probe.parse_probe("ankle-cp=-1,0.5") == ("ankle-cp", [-1.0, 0.5])


def test_the_tool_pairs_every_probe_with_b(tmp_path, capsys):
    out = tmp_path / "probes.json"
    argv = ["--episodes", "2", "--workers", "1", "--preset", "quick", "--probe",
            "step-velocity=0,0.5", "--out", str(out)]  # fmt: skip
    assert rl_probe.main(argv) == 0
    doc = json.loads(out.read_text())
    rows = {(r["rule"], r["gain"]): r for r in doc["rows"]}
    assert set(rows) == {("imu-ankle", 0.0), ("step-velocity", 0.0), ("step-velocity", 0.5)}
    # gain 0 is (b): the same falls on the same seeds, so no discordant pair
    zero = rows[("step-velocity", 0.0)]
    assert zero["fell"] == rows[("imu-ankle", 0.0)]["fell"]
    assert zero["vs_imu_ankle"]["a_only"] == zero["vs_imu_ankle"]["b_only"] == 0
    assert "| step-velocity | 0.5 |" in capsys.readouterr().out


def test_the_timing_probe_hurries_the_step_toward_a_push_on_the_swing_side():
    """A +y push while the left foot (on the +y side) swings moves the true capture point
    toward +y: with k > 0 the probe runs the gait clock fast, with k < 0 slow; a 4-dim
    task env refuses the rule."""
    from training.timing import StepTimingTask

    calm = dataclasses.replace(
        PRESETS["quick"], task_overrides=(("max_episode_steps", 250), ("pushes_per_episode", 0))
    )
    env, _ = make_arm_env(ARM["imu-ankle"], calm, B)
    timed = StepTimingTask(env)
    rates = {}
    for k in (1.0, -1.0):
        probe = StateProbe(timed, "timing-side", k, kp=B["kp"], kd_s=B["kd_s"])
        obs, _ = timed.reset(seed=1_000_003)
        probe.reset()
        inner = timed.unwrapped
        task = probe._task
        # walk on the plan's clock to the middle of the first left swing (RS: 1.4-2.1 s)
        while inner.time_s < 1.6:
            a = probe(obs)
            a[4] = 0.0
            obs, _, term, trunc, _ = timed.step(a)
            assert not (term or trunc)
        assert task.swing_foot(inner.plan.index(inner.time_s)) == 1
        inner.data.qvel[1] += 0.3  # a shove along +y: the trunk's velocity, world frame
        obs, *_ = timed.step(np.append(probe(obs)[:4], 0.0).astype(np.float32))
        rates[k] = probe(obs)[4]
    assert rates[1.0] > 0.2 and rates[-1.0] < -0.2
    with pytest.raises(ValueError, match="StepTimingTask"):
        StateProbe(env, "timing-side", 1.0)
    with pytest.raises(ValueError, match="StepTimingTask"):
        StateProbe(timed, "step-cp", 1.0)


def test_the_trunk_probe_leans_the_trunk_along_a_shove_and_b_sees_the_legs_frame():
    """A +x shove moves the true capture point forward: with k > 0 the probe pitches the
    trunk forward (+), with k < 0 back; +y makes it roll left (-). Its (b) part is (b) on
    the legs' frame, so with the trunk upright it is (b)'s action exactly."""
    from training.hip import TiltCompensated, TrunkTiltTask

    calm = dataclasses.replace(
        PRESETS["quick"], task_overrides=(("max_episode_steps", 100), ("pushes_per_episode", 0))
    )
    env, b = make_arm_env(ARM["imu-ankle"], calm, B)
    hip = TrunkTiltTask(env)
    b = TiltCompensated(b, hip)
    for axis, sign in ((0, 1.0), (1, -1.0)):
        tilts = {}
        for k in (2.0, -2.0):
            probe = StateProbe(hip, "trunk-cp", k, kp=B["kp"], kd_s=B["kd_s"])
            obs, _ = hip.reset(seed=1_000_003)
            probe.reset()
            first = probe(obs)
            np.testing.assert_array_equal(first[:4], b(obs)[:4])
            obs, *_ = hip.step(np.append(first[:4], [0.0, 0.0]).astype(np.float32))
            hip.unwrapped.data.qvel[axis] += 0.3  # a shove: the trunk's velocity, world frame
            obs, *_ = hip.step(np.append(probe(obs)[:4], [0.0, 0.0]).astype(np.float32))
            tilts[k] = probe(obs)[4 + axis]
        assert sign * tilts[2.0] > 0.1 and sign * tilts[-2.0] < -0.1
    with pytest.raises(ValueError, match="6-dim"):
        StateProbe(env, "trunk-cp", 1.0)
    with pytest.raises(ValueError, match="4-dim"):
        StateProbe(hip, "step-cp", 1.0)
