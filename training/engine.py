"""Independent calls run as Ray tasks, in a local process pool, or one after another.

The grid (`training.grid`) hands its runs to an `Engine`; every path returns the
results in the order of the calls, prints a line per finished call (its label
and wall time) under a progress bar, and gives the same numbers.

Ray: ``ray.init(address=...)`` (None: a local Ray started for the calls and shut
down after them; an address: a running cluster, ``ray start --head`` / ``ray
start --address``, see ``docs/training.md``). Each call is a task asking for its
``cpus``; a call needing more CPUs than any node has is refused before anything
starts (Ray would wait for such a node forever).
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any


class EngineError(RuntimeError):
    """The engine cannot run as asked (Ray missing for an address, calls no node can hold,
    results a cluster node wrote where this machine cannot see them)."""


@dataclass(frozen=True)
class Call:
    """One unit of work: ``fn(*args)``.

    Attributes:
        fn: a module-level function (picklable for a process pool and for Ray).
        args: its positional arguments (picklable).
        label: how the log names it (e.g. ``"estimated seed 0"``).
        cpus: CPUs it occupies (what its Ray task asks for).
    """

    fn: Callable[..., Any]
    args: tuple
    label: str
    cpus: int = 1


def import_ray():
    """The ``ray`` module, or None where it is not installed."""
    try:
        import ray
    except ImportError:
        return None
    return ray


def timed_call(fn: Callable[..., Any], args: tuple) -> tuple[Any, float]:
    """``(fn(*args), wall seconds)``: what every path runs, in the worker."""
    t0 = time.perf_counter()
    return fn(*args), time.perf_counter() - t0


class Engine:
    """Runs `Call` lists: as Ray tasks, in a local process pool, or in turn.

    Args:
        address: Ray cluster address (None: a local Ray); needs Ray.
        use_ray: use Ray when it is installed (then ``workers`` is not used: Ray
            schedules by CPUs).
        workers: local processes at a time without Ray (1: in this process).
        progress: show a progress bar (stderr) besides the line per finished call.

    Raises:
        ValueError: ``workers`` < 1.
        EngineError: an ``address`` where Ray is not installed (or ``use_ray`` off).
    """

    def __init__(
        self,
        address: str | None = None,
        use_ray: bool = True,
        workers: int = 1,
        *,
        progress: bool = True,
    ) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.ray = import_ray() if use_ray else None
        if address is not None and self.ray is None:
            raise EngineError(
                "--address needs Ray: pip install -c constraints.txt -e '.[ray]' "
                "(or drop --address)"
            )
        if self.ray is not None and workers > 1:
            print(
                f"note: Ray is installed, so it schedules the runs by CPUs and --workers "
                f"{workers} is not used (--no-ray for the local pool)",
                flush=True,
            )
        self.address, self.workers, self.progress = address, workers, progress

    @property
    def kind(self) -> str:
        """``"ray"``, ``"pool"`` or ``"sequential"``: the path `map` takes."""
        if self.ray is not None:
            return "ray"
        return "pool" if self.workers > 1 else "sequential"

    def map(self, calls: Sequence[Call], what: str = "runs") -> list[Any]:
        """Results of every call, in the order of ``calls``.

        The local pool starts them in the order given (put the slowest first); a
        failed call raises once the calls already started have ended. ``what``
        names the calls on the progress bar.
        """
        if not calls:
            return []
        from tqdm.auto import tqdm

        bar = tqdm(total=len(calls), desc=what, unit="call", disable=not self.progress)
        start = time.perf_counter()
        count = [0]

        def finished(i: int, seconds: float) -> None:
            count[0] += 1
            bar.update()
            bar.write(
                f"[{count[0]}/{len(calls)}] done: {calls[i].label} ({seconds:.0f} s; "
                f"{time.perf_counter() - start:.0f} s since start)",
                file=sys.stdout,
            )
            sys.stdout.flush()

        try:
            if self.kind == "ray":
                return self._map_ray(calls, finished)
            if self.kind == "sequential":
                out = []
                for i, c in enumerate(calls):
                    result, seconds = timed_call(c.fn, c.args)
                    out.append(result)
                    finished(i, seconds)
                return out
            return self._map_pool(calls, finished)
        finally:
            bar.close()

    def _map_pool(self, calls: Sequence[Call], finished) -> list[Any]:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        out: list[Any] = [None] * len(calls)
        # spawn: no fork of a process that may hold MuJoCo / torch state
        with ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(timed_call, c.fn, c.args): i for i, c in enumerate(calls)}
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    out[i], seconds = fut.result()
                except Exception:
                    print(f"failed: {calls[i].label}; cancelling what has not started", flush=True)
                    pool.shutdown(wait=True, cancel_futures=True)
                    raise
                finished(i, seconds)
        return out

    def _map_ray(self, calls: Sequence[Call], finished) -> list[Any]:
        ray = self.ray
        started = not ray.is_initialized()
        # WARNING: no INFO lines about the local instance; task output still reaches us
        ray.init(address=self.address, ignore_reinit_error=True, logging_level=logging.WARNING)
        try:
            self._check_fits(calls)
            remote = ray.remote(timed_call)
            refs = [remote.options(num_cpus=c.cpus).remote(c.fn, c.args) for c in calls]
            index = {ref: i for i, ref in enumerate(refs)}
            out: list[Any] = [None] * len(calls)
            pending = list(refs)
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                i = index[done[0]]
                out[i], seconds = ray.get(done[0])
                finished(i, seconds)
            return out
        finally:
            if started:  # leave a caller's own Ray session running
                ray.shutdown()

    def _check_fits(self, calls: Sequence[Call]) -> None:
        """Refuse calls that no live node has the CPUs for (they would never be scheduled)."""
        nodes = [n for n in self.ray.nodes() if n.get("Alive")]
        most = max((n.get("Resources", {}).get("CPU", 0.0) for n in nodes), default=0.0)
        need = max(c.cpus for c in calls)
        if need > most:
            raise EngineError(
                f"a run needs {need} CPUs but the largest Ray node has {most:g}: start the "
                "nodes with more --num-cpus, or run with vec_env=dummy (1 CPU a run)"
            )
