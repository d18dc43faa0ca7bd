"""The scripted walk meets the issue's targets, and its forces obey Newton's law."""

import mujoco
import numpy as np
import pytest

from suralp_env.gait import GaitParams, Phase, make_plan
from suralp_env.model import build_model
from suralp_env.rollout import contact_agreement, stance_slip

MG = 114.0 * 9.81


def test_plan_timeline_matches_the_paper():
    plan = make_plan()
    t, ph = plan.t_s, plan.phase
    assert t[-1] == pytest.approx(10.1)
    assert np.all(ph[t < 0.5] == Phase.DS)
    assert ph[np.searchsorted(t, 0.55)] == Phase.LS  # left single support first
    assert ph[np.searchsorted(t, 1.25)] == Phase.DS
    assert ph[np.searchsorted(t, 1.5)] == Phase.RS
    assert np.all(ph[t >= 9.3] == Phase.DS)  # rest
    changes = np.flatnonzero(np.diff(ph.astype(int)) != 0)
    assert np.sum(ph[changes + 1] != Phase.DS) == 10  # ten single-support phases
    # the planned CoM ends at rest above the feet
    assert plan.com[-1, 0] == pytest.approx(GaitParams().planned_distance_m, abs=1e-6)
    assert np.abs(plan.com_acc[-5:]).max() < 0.05  # m/s^2, at rest up to spline ends


def test_plan_lipm_zmp_follows_reference():
    plan = make_plan()
    zmp = plan.com[:, :2] - (0.72 / 9.81) * plan.com_acc[:, :2]
    inner = (plan.t_s > 0.1) & (plan.t_s < 10.0)  # away from the spline's end conditions
    err = np.abs(zmp - plan.zmp_ref)[inner]
    rms = np.sqrt(np.mean(err**2, axis=0))
    # measured: RMS 0.7 mm (x), 6 mm (y); max 4 mm (x), 50 mm (y) where DS ramps start
    assert rms[0] < 0.002 and rms[1] < 0.01
    assert err.max() < 0.06


def test_continuous_mode_keeps_walking():
    plan = make_plan(GaitParams(mode="continuous", duration_s=12.0))
    assert plan.phase[-1000:].tolist().count(Phase.DS) < 1000
    assert plan.foot_pos[-1, :, 0].max() > 1.5


@pytest.mark.slow
def test_zero_action_walk_targets(paper_walk):
    rec = paper_walk
    assert not rec.fell and not rec.diverged
    assert len(rec.rewards) == 1010
    distance = rec.truth["com_pos"][-1, 0] - rec.truth["com_pos"][0, 0]
    planned = GaitParams().planned_distance_m
    assert abs(distance - planned) / planned < 0.10
    assert stance_slip(rec).max() < 0.01
    assert contact_agreement(rec, 0.03) >= 0.95


@pytest.mark.slow
def test_corner_forces_obey_newton_over_the_walk(paper_walk):
    """Sum of corner normal forces = m (c_ddot - g)_z, c_ddot from the CoM path."""
    c = paper_walk.truth["com_pos"]
    acc = (c[2:] - 2 * c[1:-1] + c[:-2]) / 1e-6
    total = paper_walk.truth["corner_forces"].sum(axis=1)[1:-1]
    err = total - 114.0 * (acc[:, 2] + 9.81)
    assert np.sqrt(np.mean(err**2)) < 0.01 * MG


def test_standing_still_carries_mg():
    model = build_model()
    d = mujoco.MjData(model)
    d.qpos[2] = 0.10 + 0.28 + 0.27 + 0.124
    for _ in range(1500):
        mujoco.mj_step(model, d)
    touch = [
        d.sensor(f"{s}_corner{k}_touch").data[0] for s in ("right", "left") for k in range(1, 5)
    ]
    assert sum(touch) == pytest.approx(MG, rel=1e-3)


def test_touch_sensors_equal_mj_contact_force():
    """The truth channel (touch sensor) equals the normal of mj_contactForce per corner."""
    model = build_model()
    d = mujoco.MjData(model)
    d.qpos[2] = 0.10 + 0.28 + 0.27 + 0.124
    d.qpos[7 + 2] = 0.05  # lean the right hip a little: an uneven load
    for _ in range(800):
        mujoco.mj_step(model, d)
    mujoco.mj_forward(model, d)
    normal = {}
    f6 = np.zeros(6)
    for i in range(d.ncon):
        mujoco.mj_contactForce(model, d, i, f6)
        g = d.contact[i].geom
        name = model.geom(g[1] if g[0] == model.geom("floor").id else g[0]).name
        normal[name] = normal.get(name, 0.0) + f6[0]
    for name, f in normal.items():
        assert d.sensor(f"{name}_touch").data[0] == pytest.approx(f, abs=1e-6)


@pytest.mark.slow
def test_continuous_walk_does_not_stop_or_fall():
    import gymnasium as gym

    env = gym.make(
        "SuralpWalk-v0", gait=GaitParams(mode="continuous", duration_s=15.0), max_episode_steps=5000
    )
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(12, dtype=np.float32))
        steps += 1
        if term or trunc:
            break
    assert not term and trunc and steps == 1500  # truncated where the 15 s plan ends
    assert env.unwrapped.substeps["truth"]["com_pos"][-1, 0] > 2.0  # walking at ~0.17 m/s


def test_pushes_enter_newtons_law():
    """A push shows in truth and the recorded CoM path obeys F = m a with it included."""
    from suralp_env.rollout import record_walk

    rec = record_walk(
        seed=2, push_force_range_n=(200, 200), push_interval_s=(0.3, 0.3), max_episode_steps=80
    )
    push = rec.truth["push_force"]
    assert np.linalg.norm(push, axis=1).max() == pytest.approx(200.0)
    c = rec.truth["com_pos"]
    acc = (c[2:] - 2 * c[1:-1] + c[:-2]) / 1e-6
    m = 114.0
    f = rec.truth["foot_force_in_world"].sum(axis=1)[1:-1]
    expected = (f + push[1:-1]) / m + np.array([0, 0, -9.81])
    pushed = np.linalg.norm(push[1:-1], axis=1) > 0
    err = acc[pushed, :2] - expected[pushed, :2]
    assert np.sqrt(np.mean(err**2)) < 0.01 * 9.81
    # and without the push term, the horizontal balance would be off by F/m
    assert np.linalg.norm(acc[pushed, :2] - (f[pushed, :2] / m), axis=1).max() > 1.5  # 200/114


def test_control_rate_is_configurable():
    import gymnasium as gym

    env = gym.make("SuralpWalk-v0", control_substeps=5, info_level="substeps")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(12, dtype=np.float32))
    assert env.unwrapped.dt == pytest.approx(0.005)
    assert info["sensors"]["gyro"].shape == (5, 3)
