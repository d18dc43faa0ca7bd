"""Named random streams of an episode: pairing at the root.

An experiment compares feedback conditions (no forces, sensed, estimated) on
"the same" seeded episodes. That only holds if each source of randomness has a
generator of its own: were they to share one, a wrapper that draws a load-cell
bias before the push schedule would push its env differently from the bare
env's. So at every reset the env draws a single 64-bit episode key from its
``np_random`` (the only draw it makes there), and every stream (physics
randomisation, pushes, IMU, encoders, motor currents, load cells, anything a
wrapper adds) is a generator seeded from ``(key, crc32(name))``. For one seed
and the same actions, every condition then runs bit-identical physics, and a
stream's draws do not depend on which other streams exist or how much they
draw.

Streams of the env (`STREAMS`): ``"physics"`` (friction, payload), ``"pushes"``,
``"imu"``, ``"encoders"``, ``"effort"``; wrappers ask for their own names
(``"load_cells"``) through `SuralpWalkEnv.episode_rng`.
"""

from __future__ import annotations

import zlib

import numpy as np

STREAMS = ("physics", "pushes", "imu", "encoders", "effort")
"""The env's own streams; wrappers may add others."""


class EpisodeStreams:
    """Generators of one episode, one per name, derived from one 64-bit key."""

    def __init__(self, key: int) -> None:
        self.key = int(key)
        self._rngs: dict[str, np.random.Generator] = {}

    def get(self, name: str) -> np.random.Generator:
        """The generator of stream ``name`` (created on first use, then the same one)."""
        rng = self._rngs.get(name)
        if rng is None:
            if not isinstance(name, str) or not name:
                raise ValueError(f"a stream name must be a non-empty str, got {name!r}")
            seq = np.random.SeedSequence([self.key, zlib.crc32(name.encode())])
            rng = self._rngs[name] = np.random.Generator(np.random.PCG64(seq))
        return rng
