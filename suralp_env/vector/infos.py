"""Step infos as fixed arrays in shared memory: a schema learnt from the infos themselves.

Pickling a step's info in a worker, unpickling it in the main process and merging
the envs' infos key by key (Gymnasium's ``VectorEnv._add_info``) cost the main
process more per vector step than anything but its own env's step. An env's
infos keep one shape step after step (the same keys in the same order, each
value of the same type, dtype and shape), so instead:

- an `InfoSchema` is learnt from an info dict: its keys in order, each value's
  exact type (and for arrays, dtype and shape), and a layout of the numeric
  values in an env's row of shared memory (one block per dtype: the scalars in
  key order, then the arrays). Values of any other type (a ``str``, ``None``)
  are "object" keys: they travel pickled beside the row (a few bytes);
- each process's `InfoEncoder` writes an info that fits the schema of its env's
  last info (or another one it has learnt) into the env's row and records the
  schema's id; an info that fits none, or that a schema cannot describe (a
  nested dict, ``final_obs``, an ndarray subclass or an object array), is
  pickled as before;
- the main process rebuilds an env's info from its row (`InfoSchema.decode`:
  a fresh dict of the same types and values, as SB3's `DummyVecEnv` deep copy),
  or, when every env of a step has the same schema, builds Gymnasium's merged
  vector info in one pass (`InfoSchema.merged`): the same keys in the same
  order, dtypes, shapes, values and ``_key`` masks as ``_add_info`` env by env.
  Each key's array is then a row of one block per dtype (a view), not an array
  of its own.

A schema is a pure function of its signature, so two processes that learn the
same info's schema lay it out the same way; the main process keeps one schema
object per signature (`SchemaRegistry`) and compares schemas by identity.

The rules mirror ``_add_info`` (Gymnasium 1.x): a value of type ``int``,
``float`` or ``bool`` or a subclass of ``np.number`` is batched into an array
of ``np.dtype(type(value))``, an ``np.ndarray`` into one of its dtype and shape,
anything else into an object array.
"""

from __future__ import annotations

import hashlib
from operator import itemgetter
from typing import Any

import numpy as np

from suralp_env.vector.merge import MergeBatches

_ALIGN = 16
MAX_SCHEMAS = 16
"""Schemas an encoder learns at most (then every new kind of info is pickled)."""
PICKLED = -1
"""Schema id of an env whose payload was pickled."""

_PY = (int, float, bool)


def _classify(value) -> tuple[str, np.dtype | None, tuple[int, ...] | None] | None:
    """(kind, dtype, shape) of one info value as a schema stores it, or None if no
    schema can describe it. Kinds: "py" (a Python scalar), "np" (a numpy scalar),
    "arr" (an ndarray), "obj" (pickled beside the row)."""
    t = type(value)
    if t in _PY:
        return "py", np.dtype(t), ()
    if issubclass(t, np.number):
        return "np", np.dtype(t), ()
    if isinstance(value, dict):
        return None  # _add_info nests it: no flat layout
    if isinstance(value, np.ndarray):
        if t is not np.ndarray or value.dtype.kind not in "biufc":
            return None  # batched by _add_info as an array of its dtype: not in a row
        return "arr", value.dtype, value.shape
    return "obj", None, None


def signature_of(info: dict) -> tuple | None:
    """The signature of ``info``'s schema: ((key, type, dtype str, shape), ...), or None
    if no schema can describe it (not a dict, a nested dict, an ``final_obs`` key, an
    ndarray subclass or object array, or a key whose ``_key`` mask name is a key too)."""
    if type(info) is not dict or "final_obs" in info:
        return None
    sig = []
    for key, value in info.items():
        c = _classify(value)
        if c is None or f"_{key}" in info:
            return None
        kind, dtype, shape = c
        sig.append((key, type(value), None if dtype is None else dtype.str, shape))
    return tuple(sig)


class InfoSchema:
    """The layout of one kind of info in an env's row (see the module doc).

    Args:
        signature: `signature_of` an info.
        capacity: bytes of an env's row; ``fits_row`` says whether the layout fits.
    """

    def __init__(self, signature: tuple, capacity: int) -> None:
        self.signature = signature
        self.keys = tuple(s[0] for s in signature)
        self.types = tuple(s[1] for s in signature)
        self.mask_keys = tuple(f"_{k}" for k in self.keys)
        self.id = int.from_bytes(hashlib.blake2b(repr(signature).encode(), digest_size=7).digest())
        groups: dict[str, list] = {}  # dtype str -> [scalar positions, array positions]
        self.objects: list[int] = []
        for p, (_, _, dt, _) in enumerate(signature):
            if dt is None:
                self.objects.append(p)
            else:
                groups.setdefault(dt, [[], []])[int(signature[p][1] is np.ndarray)].append(p)
        # per group: dtype, byte offset, scalar positions, [(array position, element
        # offset, elements)], bytes
        self.groups: list[tuple[np.dtype, int, list[int], list[tuple[int, int, int]], int]] = []
        self.place: list[tuple] = [()] * len(signature)  # per key: (kind, group, element)
        offset = 0
        for g, (dt, (scalars, arrays)) in enumerate(groups.items()):
            dtype = np.dtype(dt)
            offset = -(-offset // _ALIGN) * _ALIGN
            elem = len(scalars)
            placed = []
            for e, p in enumerate(scalars):
                self.place[p] = ("py" if signature[p][1] in _PY else "np", g, e)
            for p in arrays:
                size = int(np.prod(signature[p][3], dtype=np.int64))
                placed.append((p, elem, size))
                self.place[p] = ("arr", g, elem)
                elem += size
            self.groups.append((dtype, offset, scalars, placed, elem * dtype.itemsize))
            offset += elem * dtype.itemsize
        for q, p in enumerate(self.objects):
            self.place[p] = ("obj", -1, q)
        self.nbytes = offset
        self.fits_row = offset <= capacity
        self._arrays = [(p, np.dtype(signature[p][2]), signature[p][3])
                        for p, s in enumerate(signature) if s[1] is np.ndarray]  # fmt: skip
        self._objects = itemgetter(*self.objects) if self.objects else None
        self._plan = [
            (k, pl, p) for p, (k, pl) in enumerate(zip(self.keys, self.place, strict=True))
        ]
        self._merged: MergeBatches | None = None
        self._decoders: dict[int, Any] = {}

    # ------------------------------------------------------------- one env
    def values(self, info: dict) -> list | None:
        """``info``'s values if ``info`` has this schema (same keys in order, types,
        array dtypes and shapes), else None."""
        if len(info) != len(self.keys) or tuple(info) != self.keys:
            return None
        values = list(info.values())
        if tuple(map(type, values)) != self.types:
            return None
        for p, dtype, shape in self._arrays:
            v = values[p]
            if v.dtype != dtype or v.shape != shape:
                return None
        return values

    def objects_of(self, values: list) -> tuple:
        """The object keys' values (in key order) of ``values``."""
        if self._objects is None:
            return ()
        out = self._objects(values)
        return out if len(self.objects) > 1 else (out,)

    def _row_views(self, row: np.ndarray) -> tuple[list, dict]:
        """(per group: its scalars' view, per array key position: its view) of ``row``."""
        scalars, arrays = [], {}
        for dtype, offset, pos, arr, nbytes in self.groups:
            view = row[offset : offset + nbytes].view(dtype)
            scalars.append(view[: len(pos)])
            for p, e, size in arr:
                arrays[p] = view[e : e + size].reshape(self.signature[p][3])
        return scalars, arrays

    def writer(self, row: np.ndarray):
        """``write(values)``: stores the numeric values of a fitting info (`values`) in
        ``row`` (uint8, an env's row of at least ``nbytes``). Raises OverflowError,
        ValueError or TypeError where numpy would (e.g. an int beyond int64)."""
        scalars, arrays = self._row_views(row)
        parts = [(v, itemgetter(*g[2])) for v, g in zip(scalars, self.groups, strict=True) if g[2]]
        parts += [(v, itemgetter(p)) for p, v in arrays.items()]

        def write(values: list) -> None:
            for view, get in parts:
                view[...] = get(values)

        return write

    def decode(self, rows: np.ndarray, i: int, objects: tuple) -> dict[str, Any]:
        """A fresh info dict from env ``i``'s row of ``rows`` (written by a `writer` of
        this schema) and the object keys' values: the keys, types and values of the
        info that was written."""
        cache = self._decoders
        if cache.get(-1) is not rows:
            cache.clear()
            cache[-1] = rows
        views = cache.get(i)
        if views is None:
            views = cache[i] = self._row_views(rows[i])
        scalars, arrays = views
        lists = [v.tolist() for v in scalars]
        out: dict[str, Any] = {}
        for key, (kind, g, e), p in self._plan:
            if kind == "py":
                out[key] = lists[g][e]
            elif kind == "np":
                out[key] = scalars[g][e]
            elif kind == "arr":
                out[key] = arrays[p].copy()
            else:
                out[key] = objects[e]
        return out

    # ------------------------------------------------------------ all envs
    def merged(self, rows: np.ndarray, objects: list[tuple]) -> dict[str, Any]:
        """Gymnasium's vector info of ``len(rows)`` envs whose infos all have this schema
        (``rows``: (n_envs, row bytes) uint8; ``objects``: each env's object values),
        as ``_add_info`` env by env makes it."""
        n = rows.shape[0]
        return self.merge_finish(self.merge_start(rows, objects, n), objects, n)

    def merge_start(self, rows: np.ndarray, objects: list[tuple], stop: int) -> tuple:
        """`merged` in two parts: hands out the vector info (every array, view and mask
        of it, so the Python objects a merge makes; `merge.MergeBatches` prebuilds them
        a batch of steps at a time) with the object values of envs ``0 .. stop - 1`` in
        it; `merge_finish` gathers every env's numeric values in (one ``np.take`` per
        dtype block) and the other envs' object values, once every row is written
        (``objects`` then holds theirs too). So the main process can build the info
        while its workers still step. Returns the state `merge_finish` takes."""
        if self._merged is None or self._merged.rows is not rows:
            self._merged = MergeBatches(self, rows)
        return self._merged, self._merged.start(objects, stop)

    def merge_finish(self, state: tuple, objects: list[tuple], stop: int) -> dict[str, Any]:
        """The vector info of `merge_start` (``state``) with every env's numeric values
        and envs ``stop ..``'s object values."""
        batches, part = state
        return batches.finish(part, objects, stop)


class SchemaRegistry:
    """One `InfoSchema` per signature (so that schemas compare by identity)."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._by_sig: dict[tuple, InfoSchema] = {}

    def get(self, signature: tuple) -> InfoSchema:
        schema = self._by_sig.get(signature)
        if schema is None:
            schema = self._by_sig[signature] = InfoSchema(signature, self.capacity)
        return schema


class StepInfos:
    """One vector step's infos, per env: ``schemas[i]`` (an `InfoSchema`, the info in
    the env's info row, with ``objects[i]`` its object keys' values) or, where that is
    None, ``payloads[i]`` (the step's payload as the env's group returned it, the
    main process's own for envs below ``local_stop``, unpickled copies otherwise)."""

    __slots__ = ("local_stop", "objects", "payloads", "schemas")

    def __init__(self, n_envs: int, local_stop: int) -> None:
        self.schemas: list[InfoSchema | None] = [None] * n_envs
        self.objects: list[tuple] = [()] * n_envs
        self.payloads: list[Any] = [None] * n_envs
        self.local_stop = local_stop

    def common_schema(self, stop: int | None = None) -> InfoSchema | None:
        """The schema every env's info (of envs ``0 .. stop - 1``; default all) has, if
        they all have the same one."""
        first = self.schemas[0]
        if first is None:
            return None
        for s in self.schemas[:stop]:
            if s is not first:
                return None
        return first


class InfoEncoder:
    """One process's side: writes its envs' infos into their rows when a schema fits.

    Args:
        rows: (n_envs, row bytes) uint8, every env's row (this process writes its own).
        ids: (n_envs,) int64, each env's schema id of the last step (`PICKLED` if none).
        registry: where schemas come from (the main process shares its own).
    """

    def __init__(self, rows: np.ndarray, ids: np.ndarray, registry: SchemaRegistry) -> None:
        self.rows, self.ids, self.registry = rows, ids, registry
        contiguous = ids.dtype == np.int64 and ids.flags.c_contiguous
        self._ids = memoryview(ids).cast("B").cast("q") if contiguous else ids  # (faster)
        self.learnt: dict[int, InfoSchema] = {}  # id -> schema, in the order learnt
        self.announce: dict[int, tuple] = {}  # learnt since the last `take_new`
        self._last: dict[int, tuple[InfoSchema, Any]] = {}  # env -> (schema, writer)
        self._writers: dict[tuple[int, int], Any] = {}

    def encode(self, i: int, info) -> tuple | None:
        """Write env ``i``'s ``info`` into its row if a schema fits: returns the object
        keys' values (a tuple, maybe empty) and sets ``ids[i]``; else sets ``ids[i]`` to
        `PICKLED` and returns None (the caller pickles ``info``)."""
        last = self._last.get(i)
        values = last[0].values(info) if last is not None and type(info) is dict else None
        if values is None:
            last = self._learn(i, info)
            if last is None:
                self._ids[i] = PICKLED
                return None
            values = last[0].values(info)
        schema, write = last
        try:
            write(values)
        except (OverflowError, ValueError, TypeError):
            self._ids[i] = PICKLED  # let the main process's merge raise as Gymnasium's would
            return None
        self._ids[i] = schema.id
        return schema.objects_of(values) if schema.objects else ()

    def _learn(self, i: int, info) -> tuple[InfoSchema, Any] | None:
        sig = signature_of(info) if type(info) is dict else None
        if sig is None:
            return None
        schema = self.registry.get(sig)
        if not schema.fits_row:
            return None
        if schema.id not in self.learnt:
            if len(self.learnt) >= MAX_SCHEMAS:
                return None
            self.learnt[schema.id] = schema
            self.announce[schema.id] = sig
        write = self._writers.get((i, schema.id))
        if write is None:
            write = self._writers[(i, schema.id)] = schema.writer(self.rows[i])
        self._last[i] = (schema, write)
        return self._last[i]

    def take_new(self) -> dict[int, tuple] | None:
        """Signatures learnt since the last call (id -> signature), or None."""
        if not self.announce:
            return None
        out, self.announce = self.announce, {}
        return out
