"""Privileged probes (`training.probes`, `training.tools.rl_probe`)."""

from __future__ import annotations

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
