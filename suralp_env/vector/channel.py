"""Spin-then-block signalling between two processes: a counter and a semaphore.

On a VM such as this project's machine a blocking wake-up across processes
costs far more than a round trip through a counter in shared memory that the
other side spins on (``python -m suralp_env.tools.bench --ipc`` measures both;
figures in ``docs/vector.md``). A `Signal` is one direction of such a link:

- the sender bumps the counter and then always releases the semaphore;
- the receiver spins on the counter for at most ``spin_s`` seconds, then
  acquires the semaphore in every case (immediately when the spin saw the
  counter move, blocking otherwise).

Every post is matched by exactly one acquire, so the semaphore's count stays
balanced whichever way the receiver woke up, and no side busy-waits longer
than ``spin_s`` (a worker idles on the semaphore while PPO runs its gradient
update). Spinning only pays while every process of the link has a core of its
own: on an oversubscribed machine the spinner takes CPU time the awaited
process needs. So a `LoadGate` lets a receiver spin
only while the 1-min load average leaves a core for each of the link's
processes; otherwise it blocks at once.

The acquire also orders memory: what the sender wrote before its release is
visible after the receiver's acquire, on any CPU, so the spin is only a hint.
The blocking acquire wakes every ``poll_s`` seconds to run a
liveness check (a dead peer raises instead of hanging).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

_perf = time.perf_counter


class Signal:
    """One direction of a spin-then-block link (see the module doc).

    Args:
        counter: a shared int64 memoryview (format ``"q"``) of which index
            ``slot`` is this signal's sequence counter; only the sender writes it.
        semaphore: a `multiprocessing` semaphore created with value 0.
        slot: index of the counter in ``counter``.
    """

    def __init__(self, counter: memoryview, semaphore, slot: int) -> None:
        self.counter, self.semaphore, self.slot = counter, semaphore, slot
        self.seq = 0  # posts sent (sender side) or received (receiver side)

    def post(self) -> None:
        """Sender: announce one message (its data already written)."""
        self.seq += 1
        self.counter[self.slot] = self.seq
        self.semaphore.release()

    def wait(
        self, spin_s: float, poll_s: float, check: Callable[[], None], gate: LoadGate | None = None
    ) -> None:
        """Receiver: return once the next message is there.

        Spins up to ``spin_s`` seconds on the counter (if ``gate`` is open), then
        blocks on the semaphore, calling ``check()`` every ``poll_s`` seconds of
        blocking (it raises to give up, e.g. when the peer process died).
        """
        want = self.seq + 1
        counter, slot = self.counter, self.slot
        if spin_s > 0.0 and counter[slot] < want and (gate is None or gate.open()):
            end = _perf() + spin_s
            while counter[slot] < want and _perf() < end:
                pass
        acquire = self.semaphore.acquire
        while not acquire(True, poll_s):
            check()
        self.seq = want

    def pending(self) -> bool:
        """Receiver: whether the next message has been announced (no waiting)."""
        return self.counter[self.slot] > self.seq


class LoadGate:
    """Whether spinning pays now: the 1-min load average minus the ``own`` processes
    of this pool leaves at least ``own`` cores of ``cores`` (with 0.5 of slack).
    Re-reads the load average at most every ``period_s`` seconds."""

    def __init__(self, own: int, cores: int, period_s: float = 1.0) -> None:
        self.own, self.cores, self.period_s = own, cores, period_s
        self._next = 0.0
        self._open = True

    def open(self) -> bool:
        now = _perf()
        if now >= self._next:
            self._next = now + self.period_s
            self._open = self.load() - self.own <= self.cores - self.own + 0.5
        return self._open

    @staticmethod
    def load() -> float:
        """The 1-min load average (0 where the OS has none)."""
        try:
            return os.getloadavg()[0]
        except OSError:
            return 0.0
