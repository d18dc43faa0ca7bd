"""`suralp_env.vector.infos`: step infos through the shared info rows, bit for bit as
Gymnasium's ``_add_info`` merges them and as the infos were, through key sets that
change mid-run, episode ends and infos no schema can describe."""

from __future__ import annotations

import copy
import enum
import functools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from vector_compare import action_stream, assert_identical

import suralp_env  # noqa: F401
from suralp_env.vector import SharedMemoryVectorEnv
from suralp_env.vector.infos import (
    MAX_SCHEMAS,
    PICKLED,
    InfoEncoder,
    SchemaRegistry,
    signature_of,
)
from suralp_env.vector.merge import BATCH
from suralp_env.vector.sb3 import SharedMemoryVecEnv, fresh_payload


class Colour(enum.IntEnum):
    RED = 1


def _info(t: int) -> dict:
    """An info with every kind of value Gymnasium batches differently."""
    return {
        "py_float": t / 7,
        "py_int": -(3**t),
        "py_bool": t % 2 == 0,
        "np_f32": np.float32(t / 3),
        "np_i8": np.int8(-t),
        "np_bool": np.bool_(t % 3 == 0),  # not an np.number: an object array
        "text": f"step {t}",
        "none": None,
        "enum": Colour.RED,  # an int subclass: an object array too
        "vec": np.arange(4.0) * t - 0.5,
        "mat_i32": np.arange(6, dtype=np.int32).reshape(2, 3) * t,
        "zero_d": np.array(t, dtype=np.uint16),
        "cplx": np.array([1 + 2j * t]),
        "flags": np.array([True, t % 2 == 1]),
        "nan": float("nan") if t % 2 else -0.0,
    }


def _gym_merge(infos: list[dict]) -> dict:
    venv = SyncVectorEnv.__new__(SyncVectorEnv)
    venv.num_envs = len(infos)
    out: dict = {}
    for i, info in enumerate(infos):
        out = venv._add_info(out, info, i)
    return out


def _encoders(n: int, row_bytes: int = 1 << 13):
    rows = np.zeros((n, row_bytes), np.uint8)
    ids = np.zeros(n, np.int64)
    return rows, ids, InfoEncoder(rows, ids, SchemaRegistry(row_bytes))


def test_merged_and_decoded_infos_equal_add_info_and_the_originals():
    rows, ids, enc = _encoders(3)
    for t in range(1, 4):
        infos = [_info(t + 10 * i) for i in range(3)]
        objects = [enc.encode(i, info) for i, info in enumerate(infos)]
        assert all(o is not None for o in objects) and len(set(ids)) == 1
        schema = enc.learnt[int(ids[0])]
        assert_identical(schema.merged(rows, objects), _gym_merge(infos), f"merged {t}")
        for i, info in enumerate(infos):
            decoded = schema.decode(rows, i, objects[i])
            assert_identical(decoded, info, f"decoded {t} env {i}")
            assert decoded["vec"] is not info["vec"]
    assert len(enc.learnt) == 1


def test_a_merge_in_two_parts_equals_add_info_whatever_the_rows_held_before():
    """`merge_start` with envs 0..stop-1's infos in their rows, the others' rows still
    holding an earlier step's infos and written only after it (as a worker's arrive while
    the main process builds the merge), then `merge_finish`: `_add_info`'s merge."""
    for stop in range(4):
        rows, ids, enc = _encoders(3)
        for i in range(3):
            enc.encode(i, _info(5 + i))  # the previous step's
        infos = [_info(1 + 10 * i) for i in range(3)]
        objects: list = [None] * 3
        for i in range(stop):
            objects[i] = enc.encode(i, infos[i])
        schema = enc.learnt[int(ids[0])]
        state = schema.merge_start(rows, objects, stop)
        for i in range(stop, 3):
            objects[i] = enc.encode(i, infos[i])
        assert_identical(schema.merge_finish(state, objects, stop), _gym_merge(infos), stop)


def test_merges_over_several_batches_are_add_infos_and_share_no_memory():
    """More steps than `merge.BATCH` (so prebuilt batches run out and are refilled), kept
    as a caller may keep them: each step's merge stays `_add_info`'s (values, dtypes,
    shapes, masks, and each array C-contiguous as its arrays are), and no array of one
    step shares memory with another step's or with another key's."""
    rows, ids, enc = _encoders(2)
    schema, kept = None, []
    for t in range(BATCH + 7):
        infos = [_info(t % 13 + 13 * i) for i in range(2)]  # (3**t fits int64)
        objects = [enc.encode(i, info) for i, info in enumerate(infos)]
        schema = enc.learnt[int(ids[0])]
        kept.append((schema.merged(rows, objects), _gym_merge(infos)))
    arrays = []
    for t, (got, want) in enumerate(kept):
        assert_identical(got, want, f"step {t}")
        for key, value in got.items():
            assert value.flags.c_contiguous == want[key].flags.c_contiguous, (t, key)
            if value.dtype != object:
                arrays.append(value)
    spans = sorted((a.__array_interface__["data"][0], a.nbytes) for a in arrays)
    for (a0, n0), (a1, _) in zip(spans, spans[1:], strict=False):
        assert a0 + n0 <= a1, "two merged arrays overlap"


def test_an_empty_info_merges_and_decodes_as_add_info():
    rows, ids, enc = _encoders(2)
    for _ in range(BATCH + 1):
        objects = [enc.encode(i, {}) for i in range(2)]
        schema = enc.learnt[int(ids[0])]
        assert_identical(schema.merged(rows, objects), _gym_merge([{}, {}]))
        assert_identical(schema.decode(rows, 1, objects[1]), {})


def test_fresh_payload_is_a_deep_copy():
    """`sb3.fresh_payload` (how the main process copies its own SB3 infos, as DummyVecEnv
    deep-copies them) equals `copy.deepcopy` for flat infos of every kind of value and
    for what it hands to deepcopy (nested dicts, object arrays, a reset info); arrays are
    copies, never the env's own."""
    flat = _info(3)
    flat["fortran"] = np.asfortranarray(np.arange(6.0).reshape(2, 3))
    flat["TimeLimit.truncated"] = False
    cases = [
        (flat, None),
        ({"nested": {"a": np.ones(2)}, "x": 1.0}, None),
        ({"objs": np.array([None, "a"], dtype=object)}, None),
        (flat, {"reset": np.zeros(3)}),
        ([1, 2], None),
    ]
    for payload in cases:
        got = fresh_payload(payload)
        assert_identical(got, copy.deepcopy(payload), repr(payload)[:40])
        if type(payload[0]) is dict:
            for key, value in payload[0].items():
                if isinstance(value, np.ndarray):
                    assert not np.shares_memory(got[0][key], value), key
    assert fresh_payload((flat, None))[0]["fortran"].flags.f_contiguous  # order "K"


def test_an_info_that_changes_is_rewritten_under_a_new_schema():
    rows, ids, enc = _encoders(1)
    base = {"a": 1.0, "b": np.zeros(3)}
    changes = [
        {"b": np.zeros(3), "a": 1.0},  # key order
        {"a": 1, "b": np.zeros(3)},  # a type
        {"a": 1.0, "b": np.zeros(3, np.float32)},  # a dtype
        {"a": 1.0, "b": np.zeros(4)},  # a shape
        {"a": 1.0, "b": np.zeros(3), "c": "new"},  # a key more
        {"a": 1.0},  # a key fewer
    ]
    assert enc.encode(0, base) == ()
    seen = {int(ids[0])}
    for info in changes:
        enc.encode(0, info)
        schema = enc.learnt[int(ids[0])]
        assert_identical(schema.decode(rows, 0, schema.objects_of(list(info.values()))), info)
        seen.add(int(ids[0]))
    assert len(seen) == len(changes) + 1
    enc.encode(0, base)  # back to a schema learnt before: no new one
    assert len(enc.learnt) == len(changes) + 1 and enc.take_new() is not None
    assert enc.take_new() is None  # announced once


@pytest.mark.parametrize(
    "info",
    [
        {"final_obs": np.zeros(2)},
        {"nested": {"x": 1.0}},
        {"sub": np.ma.masked_array([1.0])},
        {"objs": np.array([None, 1], dtype=object)},
        {"strs": np.array(["a"])},
        {"k": 1.0, "_k": 2.0},
    ],
    ids=["final_obs", "nested", "subclass", "object-array", "str-array", "mask-clash"],
)
def test_infos_no_schema_describes_are_pickled(info):
    rows, ids, enc = _encoders(1)
    assert signature_of(info) is None
    assert enc.encode(0, info) is None and ids[0] == PICKLED


def test_values_numpy_refuses_and_rows_too_small_are_pickled():
    rows, ids, enc = _encoders(2, row_bytes=64)
    assert enc.encode(0, {"big": 2**70}) is None and ids[0] == PICKLED  # beyond int64
    with pytest.raises(OverflowError):  # what the merge of the pickled info then raises
        _gym_merge([{"big": 2**70}])
    assert enc.encode(1, {"v": np.zeros(9)}) is None  # 72 bytes > 64
    assert enc.encode(1, {"v": np.zeros(8)}) == () and ids[1] != PICKLED


def test_an_encoder_learns_a_bounded_number_of_schemas():
    rows, ids, enc = _encoders(1)
    for k in range(MAX_SCHEMAS + 3):
        enc.encode(0, {f"key{k}": 1.0})
    assert len(enc.learnt) == MAX_SCHEMAS and ids[0] == PICKLED


class ShiftingInfo(gym.Wrapper):
    """SuralpWalk-v0 with infos that change mid-run, differently in each env (``phase``):
    keys added and dropped, a type that changes, object values of changing types."""

    def __init__(self, env: gym.Env, phase: int) -> None:
        super().__init__(env)
        self.phase, self.t = phase, 0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return obs, {**info, "resets": self.phase}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        t = self.t + self.phase
        info = dict(info)
        info["count"] = float(t) if t % 13 == 0 else t
        info["label"] = "odd" if t % 2 else None
        info["f32"] = np.float32(t / 3)
        if t % 7 == 0:
            info["extra"] = np.arange(3, dtype=np.int16) * t
        if t % 11 == 0:
            del info["fell"]
        return obs, reward, terminated, truncated, info


def _shifting(phase: int) -> gym.Env:
    env = gym.make("SuralpWalk-v0", action_mode="absolute", max_episode_steps=30)
    return ShiftingInfo(env, phase)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_changing_infos_match_sync_vector_env(mode):
    """3 envs (main + a worker of 2), infos whose keys and types change mid-run, falls,
    time limits (the reset infos of NEXT_STEP, SAME_STEP's final_info): bit for bit as
    SyncVectorEnv, steps merged in one pass from the rows and steps merged env by env."""
    fns = [functools.partial(_shifting, phase) for phase in (0, 2, 4)]
    a = SharedMemoryVectorEnv(fns, workers=1, context="fork", autoreset_mode=mode)
    b = SyncVectorEnv(fns, autoreset_mode=mode)
    merges = []
    add = a._add_info
    a._add_info = lambda *args: merges.append(1) or add(*args)  # the env-by-env merge
    try:
        assert_identical(a.reset(seed=2), b.reset(seed=2), "reset")
        ends = one_pass = 0
        for t, act in enumerate(action_stream(3, 150, seed=4)):
            merges.clear()
            ra, rb = a.step(act), b.step(act)
            assert_identical(ra, rb, f"step {t}")
            ends += int(ra[2].sum() + ra[3].sum())
            one_pass += not merges
        assert ends >= 8 and 150 > one_pass > 30, one_pass
        in_rows, passed_on = a._pool.info_counts
        if mode == "NextStep":  # every info (reset infos too) is flat: all in the rows
            assert (in_rows, passed_on) == (450, 0)
        else:  # the final step's (final_obs, final_info, reset info) is pickled
            assert in_rows > 4 * passed_on > 0
    finally:
        a.close()
        b.close()


def _monitored(phase: int):
    return Monitor(_shifting(phase))


@pytest.mark.slow
def test_changing_infos_match_dummy_vec_env():
    """The same through SB3: the episode end's terminal_observation, Monitor's episode and
    the reset infos pickled, the other steps decoded from the rows, as DummyVecEnv."""
    fns = [functools.partial(_monitored, phase) for phase in (0, 2, 4)]
    a = SharedMemoryVecEnv(fns, workers=1, context="fork")
    b = DummyVecEnv(fns)
    try:
        a.seed(3)
        b.seed(3)
        assert_identical(a.reset(), b.reset(), "reset")
        dones = 0
        for t, act in enumerate(action_stream(3, 150, seed=5)):
            ra, rb = a.step(act), b.step(act)
            for info in ra[3] + rb[3]:  # Monitor's episode summary carries wall-clock "t"
                info.get("episode", {}).pop("t", None)
            assert_identical(ra, rb, f"step {t}")
            assert_identical(a.reset_infos, b.reset_infos, f"reset infos {t}")
            dones += int(ra[2].sum())
        assert dones >= 8
        in_rows, pickled = a._pool.info_counts
        assert in_rows > 4 * pickled > 0
    finally:
        a.close()
        b.close()
