"""Bit-exact digests of SuralpWalk-v0 steps: what the env's speed work must not change.

Each case runs a few hundred steps of one configuration (noise, pushes, domain
randomisation, both action modes, both info levels, a plan's end, resets after falls
and truncations; the bare env, then the sensed and estimated force observations on
it) and digests every step's observation, reward, flags, ``info`` and
`substeps` arrays: dtype, shape and bytes of each array, type and repr of each
scalar, keys sorted. ``data/step_digests.json`` holds the digests recorded by
running this module on the env's code before its per-step overhead was cut
(main at 583a916; the bare env's and the sensed cases' digests were the same at aab6515)::

    PYTHONPATH=. python tests/suralp_env/step_digests.py tests/suralp_env/data/step_digests.json

`test_env_speed.py` re-runs the cases and compares. A deliberate change of the env's
outputs (new physics, a new info key) re-records the file with the same command and
says so in its commit message.

Re-recorded on purpose (issue 12, branch speed12b): ``estimated-effort-aware`` only.
The compiled estimator core computes the 3x3 products of its inverse-dynamics target
as plain loops instead of BLAS calls (each call cost more than its arithmetic); the
sums round differently in the last bits, so the estimated corner forces move by at
most 3.7e-13 N over the case (the tests hold the compiled core to the Python
reference within 1e-6 N on whole walks). Every other case's digests, the bare env's,
the sensed cases' and ``estimated-paper`` among them, are unchanged.
"""

from __future__ import annotations

import hashlib
import json
import sys

import gymnasium as gym
import numpy as np

import suralp_env  # noqa: F401  (registers the env)
from suralp_env.gait import GaitParams
from suralp_env.sensors import EffortModel, SensorNoise

CASES: dict[str, dict] = {
    "default-zero": dict(kwargs={}, steps=300, seed=0, action=0.0),
    "noisy-pushed-random": dict(
        kwargs=dict(
            sensor_noise=SensorNoise.realistic(),
            friction_range=(0.6, 1.0),
            payload_mass_range_kg=(0.0, 10.0),
            push_force_range_n=(80.0, 160.0),
            push_interval_s=(0.3, 0.6),
        ),
        steps=300,
        seed=1,
        action=0.3,
    ),  # fmt: skip
    "absolute-effort-substeps": dict(
        kwargs=dict(
            action_mode="absolute",
            observe_joint_effort=True,
            info_level="substeps",
            sensor_noise=SensorNoise(gyro_noise_std=0.01, accel_bias_std=0.05),
        ),
        steps=200,
        seed=2,
        action=0.05,
    ),  # fmt: skip
    "short-paper-ideal-effort": dict(
        kwargs=dict(gait=GaitParams(n_steps=1, duration_s=1.6), effort_model=EffortModel()),
        steps=220,
        seed=3,
        action=0.0,
    ),  # fmt: skip
    "continuous-truncated": dict(
        kwargs=dict(gait=GaitParams(mode="continuous", duration_s=1.2), target_speed_mps=0.2),
        steps=260,
        seed=4,
        action=0.1,
    ),  # fmt: skip
    # the force-observation wrappers on top (their features, info and substeps too)
    "sensed-faults-pushed": dict(
        wrapper="sensed",
        kwargs=dict(push_force_range_n=(80.0, 160.0), push_interval_s=(0.3, 0.6)),
        steps=200,
        seed=5,
        action=0.2,
    ),
    "sensed-ideal": dict(wrapper="sensed-ideal", kwargs={}, steps=100, seed=6, action=0.0),
    "estimated-effort-aware": dict(
        wrapper="estimated:effort-aware",
        kwargs=dict(sensor_noise=SensorNoise.realistic(), info_level="substeps"),
        steps=150,
        seed=7,
        action=0.2,
    ),
    "estimated-paper": dict(wrapper="estimated:paper", kwargs={}, steps=100, seed=8, action=0.0),
}


def _feed(h, value, path: str) -> None:
    h.update(path.encode())
    if isinstance(value, dict):
        for k in sorted(value):
            _feed(h, value[k], f"{path}/{k}")
    elif isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (list, tuple)):
        h.update(f"{type(value).__name__}{len(value)}".encode())
        for i, v in enumerate(value):
            _feed(h, v, f"{path}[{i}]")
    else:  # scalars: the type too (a float must stay a float, a bool a bool)
        h.update(f"{type(value).__name__}:{value!r}".encode())


def digest(*values) -> str:
    """A short hex digest of nested dicts/lists of arrays and scalars."""
    h = hashlib.sha256()
    for i, v in enumerate(values):
        _feed(h, v, f"#{i}")
    return h.hexdigest()[:16]


def _wrapped(wrapper: str, kwargs: dict) -> gym.Env:
    from wrappers import EstimatedForceObservation, ForceSensorModel, SensorForceObservation

    env = gym.make("SuralpWalk-v0", **kwargs).unwrapped
    if wrapper == "sensed":
        model = ForceSensorModel.realistic(random_fault_rate_per_min=20.0)
        return SensorForceObservation(env, model, include_contact=True)
    if wrapper == "sensed-ideal":
        return SensorForceObservation(env, ForceSensorModel())
    preset = wrapper.split(":")[1]  # "estimated:<preset>"
    return EstimatedForceObservation(env, preset, include_contact=True)


def run_case(name: str) -> list[str]:
    """Digests of every reset and step of case ``name`` (`CASES`)."""
    case = CASES[name]
    if "wrapper" in case:
        env = _wrapped(case["wrapper"], case["kwargs"])
    else:
        env = gym.make("SuralpWalk-v0", **case["kwargs"]).unwrapped
    rng = np.random.default_rng(case["seed"])
    out = [digest(*env.reset(seed=case["seed"]))]
    for _ in range(case["steps"]):
        action = (case["action"] * rng.uniform(-1, 1, 12)).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append(digest(obs, reward, terminated, truncated, info, env.unwrapped.substeps))
        if terminated or truncated:
            out.append(digest(*env.reset()))
    env.close()
    return out


def main(argv: list[str]) -> int:
    path = argv[0]
    data = {name: run_case(name) for name in CASES}
    with open(path, "w") as f:
        json.dump(data, f, indent=0)
        f.write("\n")
    print(f"{path}: {sum(map(len, data.values()))} digests of {len(data)} cases")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
