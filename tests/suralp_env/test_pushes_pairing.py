"""Pushes, friction and pairing: one seed, the same physics in every feedback condition."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import suralp_env
import wrappers  # noqa: F401  (registers the force conditions)
from suralp_env import Push, PushDistribution, PushSchedule, SensorNoise, substeps
from suralp_env.streams import EpisodeStreams

RANDOMISED = dict(
    pushes=PushDistribution.recovery(window_s=(0.3, 0.6)),
    sensor_noise=SensorNoise.realistic(),
    payload_mass_range_kg=(0.0, 10.0),
    friction_range=(0.6, 1.0),
)


def _trajectory(env: gym.Env, seed: int, steps: int, action) -> tuple[np.ndarray, np.ndarray]:
    env.reset(seed=seed)
    pos, force = [], []
    for _ in range(steps):
        _, _, term, trunc, info = env.step(action)
        truth = substeps(env)["truth"]  # the per-substep arrays, at any info level
        pos.append(truth["base_pos"])
        force.append(truth["corner_forces"])
        if term or trunc:
            break
    env.close()
    return np.concatenate(pos), np.concatenate(force)


def test_recovery_pushes_cover_every_phase_of_a_stride():
    dist = PushDistribution.recovery()
    gait = suralp_env.GaitParams()
    stride = 2 * gait.step_period_s
    assert dist.window_s[1] - dist.window_s[0] == pytest.approx(2 * stride)  # two strides
    # at least 5 s of the walk remain after the push for a fall to show
    assert gait.duration_s - (dist.window_s[1] + dist.duration_s) >= 5.0
    rng = np.random.default_rng(0)
    starts, mags = [], []
    for _ in range(4000):
        (p,) = dist.draw(rng, 0.01, 10.1).pushes
        starts.append(p.start_s)
        mags.append(np.linalg.norm(p.force_n))
        assert p.force_n[2] == 0.0 and p.duration_s == 0.1
    phase = ((np.array(starts) - dist.window_s[0]) % stride) / stride
    counts, _ = np.histogram(phase, bins=6, range=(0, 1))
    assert counts.min() > 0.85 * 4000 / 6  # uniform over the stride
    assert min(mags) >= 250.0 and max(mags) <= 500.0


def test_interval_pushes_and_validation():
    sched = PushDistribution(force_range_n=(100, 100), interval_s=(1.0, 1.0)).draw(
        np.random.default_rng(1), 0.01, 5.0
    )
    assert [p.start_s for p in sched] == pytest.approx([1.0, 2.0, 3.0, 4.0])
    assert np.linalg.norm(sched.force_at(1.05)) == pytest.approx(100.0)
    assert np.array_equal(sched.force_at(1.1), np.zeros(3))  # ended
    with pytest.raises(ValueError, match="force_range_n"):
        PushDistribution(force_range_n=(5, 1))
    with pytest.raises(ValueError, match="force_n"):
        Push(1.0, (1.0, np.nan, 0.0), 0.1)
    with pytest.raises(ValueError, match="a push is"):
        PushSchedule([(1.0, 2.0)])
    with pytest.raises(ValueError, match="not both"):
        suralp_env.SuralpWalkEnv(pushes=PushDistribution(), push_force_range_n=(1, 2))


def test_streams_do_not_depend_on_each_other():
    a, b = EpisodeStreams(42), EpisodeStreams(42)
    b.get("load_cells").normal(size=1000)  # another stream draws first, and a lot
    assert np.array_equal(a.get("pushes").uniform(size=5), b.get("pushes").uniform(size=5))
    c = EpisodeStreams(42)  # different names, different streams
    assert not np.array_equal(c.get("imu").uniform(size=5), c.get("pushes").uniform(size=5))
    assert c.get("imu") is c.get("imu")


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("SuralpWalkSensedForces-v0", {}),
        (
            "SuralpWalkSensedForces-v0",
            {"sensor_model": wrappers.ForceSensorModel.realistic(random_fault_rate_per_min=30.0)},
        ),
        ("SuralpWalkEstimatedForces-v0", {"estimator_config": "effort-aware"}),
        ("SuralpWalkEstimatedForces-v0", {"estimator_config": "paper"}),
    ],
)
def test_conditions_run_bit_identical_physics(env_id, kwargs):
    """Same seed and actions: the bare env and each force condition see the same world."""
    action = np.full(12, 0.3, dtype=np.float32)
    bare = _trajectory(gym.make("SuralpWalk-v0", **RANDOMISED), 7, 80, action)
    other = _trajectory(gym.make(env_id, **RANDOMISED, **kwargs), 7, 80, action)
    assert np.array_equal(bare[0], other[0]) and np.array_equal(bare[1], other[1])
    # and the seed matters: another seed pushes differently
    third = _trajectory(gym.make("SuralpWalk-v0", **RANDOMISED), 8, 80, action)
    assert not np.array_equal(bare[0], third[0])


def test_training_task_is_paired_across_conditions():
    from training.config import TaskConfig
    from training.envs import make_env

    task = dataclasses.replace(TaskConfig(), push_window_s=(0.3, 0.6), max_episode_steps=60)
    runs = []
    for feedback in ("none", "sensed", "estimated"):
        env = make_env(feedback, task)
        env.reset(seed=3)
        pos = []
        for _ in range(60):
            _, _, term, trunc, info = env.step(np.array([0.5, -0.5, 0.2, 0.2], dtype=np.float32))
            pos.append(info["truth"]["base_pos"])
            if term or trunc:
                break
        runs.append(np.concatenate(pos))
        assert np.linalg.norm(info["truth"]["push_force"], axis=1).max() >= 0.0
        env.close()
    assert all(np.array_equal(runs[0], r) for r in runs[1:])


def test_friction_reaches_the_contacts():
    """MuJoCo takes the larger friction of a contact's geoms: the floor must follow too."""
    env = gym.make("SuralpWalk-v0", friction_range=(0.3, 0.3))
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(12, dtype=np.float32))
    d = env.unwrapped.data
    assert d.ncon >= 4
    assert np.allclose(d.contact.friction[: d.ncon, 0], 0.3)
    nominal = gym.make("SuralpWalk-v0")
    nominal.reset(seed=0)
    nominal.step(np.zeros(12, dtype=np.float32))
    dn = nominal.unwrapped.data
    assert np.allclose(dn.contact.friction[: dn.ncon, 0], 1.0)


def test_low_friction_slips_where_nominal_does_not():
    """Physics, not bookkeeping: a sideways shove slides the feet on ice only."""

    def slip(mu: float) -> float:
        env = gym.make("SuralpWalk-v0", friction_range=(mu, mu))
        env.reset(seed=0)
        env.unwrapped.schedule_pushes([(0.05, (0.0, 600.0, 0.0), 0.3)])
        feet0 = None
        for _ in range(40):
            _, _, term, _, info = env.step(np.zeros(12, dtype=np.float32))
            feet = substeps(env)["truth"]["foot_pos"]
            feet0 = feet[0] if feet0 is None else feet0
            if term:
                break
        return float(np.abs(feet[-1, :, 1] - feet0[:, 1]).max())

    assert slip(0.1) > 10 * max(slip(1.0), 1e-4)


def test_push_reaches_the_trunk_and_reset_options_set_it():
    env = gym.make("SuralpWalk-v0")
    _, info = env.reset(seed=0, options={"pushes": [(0.0, (50.0, -20.0, 0.0), 0.05)]})
    assert info["pushes"] == [(0.0, (50.0, -20.0, 0.0), 0.05)]
    _, _, _, _, info = env.step(np.zeros(12, dtype=np.float32))
    inner = env.unwrapped
    assert np.array_equal(info["push_force_n"], [50.0, -20.0, 0.0])
    assert np.array_equal(substeps(env)["truth"]["push_force"][0], [50.0, -20.0, 0.0])
    assert np.array_equal(inner.data.xfrc_applied[inner.physics.trunk_body, :3], [50, -20, 0])
    # a distribution through the options, and the next plain reset is back to none
    _, info = env.reset(seed=1, options={"pushes": PushDistribution.recovery()})
    assert len(info["pushes"]) == 1
    _, info = env.reset(seed=1)
    assert info["pushes"] == []
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"push": []})


def test_pushes_reach_async_vector_envs():
    """Through a gym.make kwarg and through reset options, in worker processes."""
    venv = gym.make_vec(
        "SuralpWalk-v0",
        num_envs=2,
        vectorization_mode="async",
        pushes=PushDistribution.recovery(window_s=(0.0, 0.004)),  # starts at t = 0
    )
    try:
        venv.reset(seed=[0, 1])
        _, _, _, _, info = venv.step(np.zeros((2, 12), dtype=np.float32))
        forces = np.asarray(info["push_force_n"])
        assert forces.shape == (2, 3) and (np.linalg.norm(forces, axis=1) >= 250).all()
        assert not np.array_equal(forces[0], forces[1])
        venv.reset(seed=[0, 1], options={"pushes": [(0.0, (0.0, 77.0, 0.0), 0.5)]})
        _, _, _, _, info = venv.step(np.zeros((2, 12), dtype=np.float32))
        assert np.array_equal(np.asarray(info["push_force_n"]), [[0, 77, 0], [0, 77, 0]])
    finally:
        venv.close()


def test_nonzero_payload_reaches_the_model():
    env = gym.make("SuralpWalk-v0", payload_mass_range_kg=(15.0, 15.0))
    env.reset(seed=0)
    model = env.unwrapped.model
    assert mujoco.mj_getTotalmass(model) == pytest.approx(114.0 + 15.0)
