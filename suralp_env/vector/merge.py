"""Gymnasium's merged vector info of one `InfoSchema`, built a batch of steps at a time.

What a merge of ``n`` infos of one schema has to make per step is mostly Python
objects: a fresh array per key (an array of ``n`` for a scalar key, ``(n, *shape)``
for an array key), a ``_key`` mask per key and the dict of them all, in
``_add_info``'s key order. Made one by one after a 200 us env step (cold caches),
that was ~11 us a step for the bare env's 11 keys. So `MergeBatches` makes them
for `BATCH` steps at once: one array per dtype group of the schema (and one of
masks, one per object key) holding that many steps, every per-step, per-key
array a view of it (made by numpy's own iteration, not one Python call each),
and the dicts with ``dict(zip(...))``. A step then takes the next prebuilt dict
and fills its numbers with one ``np.take`` per dtype group, gathering every
env's values of that group from the shared rows in the merged layout.

Each step's arrays are its own (no two steps share an element), contiguous and
laid out as ``_add_info``'s: a scalar key's values a contiguous ``(n,)`` array,
an array key's a contiguous ``(n, *shape)`` one; only their ``base`` is the
batch's array (a kept info keeps its batch's memory alive: a few KB).
"""

from __future__ import annotations

from typing import Any

import numpy as np

BATCH = 32
"""Steps whose merged infos are prebuilt at once."""


class MergeBatches:
    """Merged infos of ``schema`` over the ``(n_envs, row bytes)`` uint8 ``rows``.

    `start` hands out the next step's prebuilt info with the object values of envs
    ``0 .. stop - 1`` in it; `finish` gathers every env's numbers from the rows and
    the other envs' object values (see the module doc).
    """

    def __init__(self, schema, rows: np.ndarray, batch: int = BATCH) -> None:
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.batch = batch
        self.rows = rows
        n = self.n = rows.shape[0]
        self.keys2 = [k for key, mkey in zip(schema.keys, schema.mask_keys, strict=True)
                      for k in (key, mkey)]  # fmt: skip
        self.n_keys = len(schema.keys)
        # per dtype group: (source to gather from, indices into it, merged size,
        # {key position: offset of its values in the merged group})
        self.groups: list[tuple[np.ndarray, np.ndarray, int, dict[int, int]]] = []
        for dtype, offset, scalars, arrays, nbytes in schema.groups:
            source, stride = _source(rows, dtype, offset, nbytes)
            env = np.arange(n, dtype=np.intp)[:, None] * stride  # (n, 1)
            parts, where, at = [], {}, 0
            for e, p in enumerate(scalars):
                parts.append((env + e).ravel())  # key-major: env i's value at i
                where[p] = at
                at += n
            for p, e, size in arrays:
                parts.append((env + e + np.arange(size)).ravel())  # env-major (n, size)
                where[p] = at
                at += n * size
            index = np.concatenate(parts) if parts else np.zeros(0, np.intp)
            self.groups.append((source, index, at, where))
        self._takes = [g[0].take for g in self.groups]
        self._indices = [g[1] for g in self.groups]
        self._plan = []  # per key: (group or -1, offset in the group, values, shape, object)
        for j, (kind, g, e) in enumerate(schema.place):
            shape = schema.signature[j][3]
            if kind == "obj":
                self._plan.append((-1, 0, 0, (), e))
            else:
                size = n * int(np.prod(shape, dtype=np.int64))
                self._plan.append((g, self.groups[g][3][j], size, shape, e))
        self._ready: list[tuple] = []

    def _refill(self) -> None:
        """Prebuild `batch` steps' infos (see the module doc); every list of views is
        made by iterating an array (numpy makes the views), every dict by ``zip``."""
        k, n, n_keys = self.batch, self.n, self.n_keys
        blocks = [np.empty((k, size), dtype=src.dtype) for src, _, size, _ in self.groups]
        masks = list(np.ones((k * n_keys, n), dtype=np.bool_))  # step s, key j: s * n_keys + j
        columns = []
        per_key: list[list] = []
        for j, (g, at, size, shape, e) in enumerate(self._plan):
            if g < 0:  # an object key
                column = list(np.full((k, n), fill_value=None, dtype=object))
                columns.append([(c, e) for c in column])
                per_key.append(column)
            elif shape:
                view = np.reshape(blocks[g][:, at : at + size], (k, n, *shape), copy=False)
                per_key.append(list(view))
            else:
                per_key.append(list(blocks[g][:, at : at + size]))
            per_key.append(masks[j::n_keys])
        keys2 = self.keys2
        # (every list has k items: zip's strict check is left out on this path)
        infos = [dict(zip(keys2, v, strict=False)) for v in zip(*per_key, strict=False)]
        if not per_key:  # an empty info
            infos = [{} for _ in range(k)]
        dests = list(zip(*map(list, blocks), strict=False)) if blocks else [()] * k
        cols = list(zip(*columns, strict=False)) if columns else [()] * k
        ready = list(zip(infos, dests, cols, strict=False))
        ready.reverse()  # popped from the end: in order
        self._ready = ready

    def start(self, objects: list[tuple], stop: int) -> tuple:
        """The next step's info, with envs ``0 .. stop - 1``'s object values in it;
        returns the state `finish` takes."""
        if not self._ready:
            self._refill()
        state = self._ready.pop()
        for column, e in state[2]:
            for i in range(stop):
                column[i] = objects[i][e]
        return state

    def finish(self, state: tuple, objects: list[tuple], stop: int) -> dict[str, Any]:
        """The info of `start`'s ``state`` with every env's numbers (from the rows) and
        envs ``stop ..``'s object values."""
        info, dests, columns = state
        for take, index, dest in zip(self._takes, self._indices, dests, strict=True):
            take(index, None, dest, "clip")  # ndarray.take: np.take's wrapper costs ~0.6 us
        for column, e in columns:
            for i in range(stop, self.n):
                column[i] = objects[i][e]
        return info


def _source(rows: np.ndarray, dtype: np.dtype, offset: int, nbytes: int):
    """(a 1-D array of ``dtype`` over the rows from env 0's group at ``offset``, its
    stride in elements from one env's row to the next): the rows' memory itself when
    the layout allows, else a 2-D view, which `np.take` gathers from all the same."""
    n, row = rows.shape
    size = dtype.itemsize
    contiguous = rows.dtype == np.uint8 and rows.flags.c_contiguous
    if contiguous and row % size == 0 and offset % size == 0 and n > 0:
        flat = rows.reshape(-1)[offset : offset + (n - 1) * row + nbytes]
        return flat.view(dtype), row // size
    return rows[:, offset : offset + nbytes].view(dtype), nbytes // size
