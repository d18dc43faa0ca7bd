"""Cached numpy views that survive `pickle` and `copy.deepcopy`.

The estimator's hot loop writes into, and reads from, views kept once: slices of an
``MjData``'s buffers (attribute access builds a new array every time) and slices or
reshapes of its own work arrays. ``pickle`` and ``copy.deepcopy`` copy every array on
its own, so a view comes back as an independent array: writes to it no longer reach
its base (nor reads see the base's updates), and a copied estimator silently computes
with stale kinematics. `RebindsViews` leaves such views out of the copied state and
builds them again on the copy's own arrays.
"""

from __future__ import annotations


class RebindsViews:
    """Mixin: the views named in ``_VIEWS`` are rebuilt by ``_bind_views()`` after a copy.

    A class lists the attributes that are views (not state) in ``_VIEWS``, builds them
    in ``_bind_views()`` (called from its ``__init__`` too), and never keeps state only
    in a view: what the view shows lives in its base, which is copied.
    """

    _VIEWS: tuple[str, ...] = ()

    def _bind_views(self) -> None:
        raise NotImplementedError

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in self._VIEWS:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()
