"""`EnvPool`: the main process's side of a `suralp_env.vector` vector env.

The envs are split into contiguous groups, one per process: group 0 (env 0 and
maybe more) is stepped here in the main process while the workers step theirs,
so 2 envs keep 2 cores busy (a pool whose envs all live in workers leaves the
main process idle while its workers share the cores). By default there are
``min(n_envs, cores) - 1`` workers and the main process gets the smallest
group (it also merges the results): 4 envs on 2 cores are 2 here + 2 in one
worker.

The worker processes themselves (start, replies, death, reaping) are
`handles.WorkerHandle`s.

A step: write the actions into shared memory and post each worker's command
signal (`step_async`); step group 0 here, then collect each worker's reply
(`step_wait`). Other commands (reset, attribute access, method calls) send a
pickled argument over the worker's pipe and reply the same way.

Failures: an exception in any env, here or in a worker, is re-raised as
`SubEnvError` naming the env index, once every process has replied (the pool
stays in step and usable, e.g. for a reset); a worker that died (killed from
outside, crashed) is noticed within ``poll_s`` of waiting for it and raises
`SubEnvError` too, after which the pool refuses to step. `close` ends every
worker (asked first, then terminated, then killed) and reaps it.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from typing import Any

import cloudpickle
import gymnasium as gym
import numpy as np

from suralp_env.vector.buffers import CMD, CMD_DTYPE, SharedBuffers
from suralp_env.vector.channel import LoadGate
from suralp_env.vector.errors import ErrorReport, SubEnvAttributeError, SubEnvError
from suralp_env.vector.handles import WorkerHandle, group_sizes, usable_cores
from suralp_env.vector.infos import InfoEncoder, InfoSchema, SchemaRegistry, StepInfos
from suralp_env.vector.runner import EnvGroup
from suralp_env.vector.worker import CALL, ERROR, STEP

DEFAULT_SPIN_US = 2000.0
"""Spin budget of each wait [us] when every process has a core of its own."""

__all__ = ["DEFAULT_SPIN_US", "EnvPool", "group_sizes", "usable_cores"]


class EnvPool:
    """``len(env_fns)`` envs over the main process and ``workers`` worker processes.

    Args:
        env_fns: constructors of the envs (picklable by cloudpickle unless
            ``context="fork"``); each process builds its own envs.
        mode: the step semantics (`runner.MODES`).
        workers: worker processes, 0 .. n_envs - 1; default ``min(n_envs, cores) - 1``.
        spin_us: how long each wait spins before blocking [us]; default
            `DEFAULT_SPIN_US` when the processes fit the cores, else 0 (spinning
            would take the core a waited-for process needs).
        context: multiprocessing start method; default "forkserver" (safe with
            threads in the main process, e.g. torch's), else "spawn".
        blob_bytes: shared buffer per worker for the pickled infos of a step;
            larger replies go over the pipe.
        reward_dtype: dtype of the rewards buffer.
        poll_s: how often a blocked wait checks that the worker is alive [s].
        load_gate: spin only while the load average leaves a core per process
            (`channel.LoadGate`); False spins whatever the load.
        info_schemas: step infos that fit a schema cross processes as fixed arrays
            in shared memory (`suralp_env.vector.infos`); False pickles them all.
        info_bytes: each env's info row in shared memory; an info whose numeric
            values do not fit is pickled.
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], gym.Env]],
        mode: str,
        *,
        workers: int | None = None,
        spin_us: float | None = None,
        context: str | None = None,
        blob_bytes: int = 1 << 18,
        reward_dtype: type = np.float64,
        poll_s: float = 0.05,
        load_gate: bool = True,
        info_schemas: bool = True,
        info_bytes: int = 1 << 13,
    ) -> None:
        n = len(env_fns)
        if n < 1:
            raise ValueError("env_fns must hold at least one env constructor")
        cores = usable_cores()
        workers = min(n, cores) - 1 if workers is None else workers
        if not 0 <= workers <= n - 1:
            raise ValueError(f"workers must be in 0..{n - 1} for {n} envs, got {workers}")
        if spin_us is None:
            spin_us = DEFAULT_SPIN_US if workers + 1 <= cores else 0.0
        if spin_us < 0:
            raise ValueError(f"spin_us must be >= 0, got {spin_us}")
        if context is None:
            context = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        self.n_envs, self.mode, self.poll_s = n, mode, poll_s
        self.spin_s = spin_us * 1e-6
        self.gate = LoadGate(workers + 1, cores) if load_gate else None
        self.sizes = group_sizes(n, workers + 1)
        self.workers: list[WorkerHandle] = []
        self.local: EnvGroup | None = None
        self.closed = False
        self._broken: SubEnvError | None = None
        self._pending = False
        self._errors: list[tuple[ErrorReport, int | None]] = []
        self._checkers: dict[int, Callable[..., None]] = {}
        self.info_schemas = info_schemas
        self.schemas: dict[int, InfoSchema] = {}  # schema id -> schema, of every process
        # step infos so far, through the rows and pickled/passed on (the main process's
        # own infos counted only where it encodes them: not through SB3 nor without schemas)
        self.info_counts = [0, 0]
        first = _build(env_fns[0], 0)
        local_envs = [first]
        try:
            ctx = mp.get_context(context)
            self.bufs = SharedBuffers(
                ctx, first.observation_space, first.action_space, n, workers,
                reward_dtype, blob_bytes, info_bytes,
            )  # fmt: skip
            self.registry = SchemaRegistry(self.bufs.info_bytes)
            self._ids = memoryview(self.bufs.info_ids).cast("B").cast("q")  # Python ints
            self._start_workers(ctx, env_fns, mode)
            local_envs += [_build(fn, i) for i, fn in enumerate(env_fns[1 : self.sizes[0]], 1)]
            encoder = None
            if info_schemas and mode != "sb3":  # SB3: this process's infos are copied
                b = self.bufs  # as they are (`sb3.fresh_payload`), no row needed
                encoder = InfoEncoder(b.info_rows, b.info_ids, self.registry)
            self.local = EnvGroup(local_envs, 0, self.bufs, mode, encoder=encoder)
            self._handshake(local_envs)
        except BaseException:
            self.local = self.local or EnvGroup(local_envs, 0, None, mode)  # type: ignore[arg-type]
            self.close()
            raise

    # -------------------------------------------------------------- start-up
    def _start_workers(self, ctx, env_fns, mode: str) -> None:
        start = self.sizes[0]
        for w, size in enumerate(self.sizes[1:]):
            self.workers.append(
                WorkerHandle.launch(
                    ctx, w, start, list(env_fns[start : start + size]), self.bufs, mode,
                    self.spin_s, self.gate, self.info_schemas,
                )
            )  # fmt: skip
            start += size

    def _handshake(self, local_envs: list[gym.Env]) -> None:
        obs_space, act_space = local_envs[0].observation_space, local_envs[0].action_space
        spaces = [(e.observation_space, e.action_space) for e in local_envs]
        for w in self.workers:
            spaces += w.spaces(self.poll_s, self._checker(w))
        for i, (obs, act) in enumerate(spaces):
            if obs != obs_space:
                raise RuntimeError(
                    f"env {i}'s observation space {obs} differs from env 0's {obs_space}"
                )
            if act != act_space:
                raise RuntimeError(f"env {i}'s action space {act} differs from env 0's {act_space}")

    # ------------------------------------------------------------------ step
    def step_async(self, actions) -> None:
        """Store ``actions`` (n_envs, *action shape) and start the workers' steps."""
        if self.closed or self._broken is not None:
            self._check_usable()
        if self._pending:
            raise RuntimeError("step_async called twice without step_wait in between")
        char = self.bufs.put_actions(actions)
        ctl = self.bufs.control
        for w in self.workers:
            ctl[w.base + CMD] = STEP
            ctl[w.base + CMD_DTYPE] = ord(char)
            w.cmd.post()
        self._pending = char

    def step_wait(self) -> StepInfos:
        """Step group 0 here, then collect the workers; returns every env's step info
        (`StepInfos`). Raises `SubEnvError` (after every reply is in) if any env raised."""
        out = self.step_local()
        self.collect(out)
        return out

    def step_local(self) -> StepInfos:
        """`step_wait`'s first part: step group 0 here; returns the step's `StepInfos`
        with group 0's infos in it. The caller may work on them while the workers
        still step, and must then call `collect`."""
        char = self._pending
        if not char:
            raise RuntimeError("step_wait called without step_async")
        self._pending = False
        out = StepInfos(self.n_envs, self.local.stop)
        try:  # as _in_step, without a context manager's ~1.4 us on every step
            payloads, errors = self.local.step(char)
            if errors:
                self._errors += [(e, os.getpid()) for e in errors]
            elif self.local.encoder is None:  # (SB3, or no schemas) passed on as they are
                out.payloads[: len(payloads)] = payloads
            else:
                new, objects, rest = self.local.encode_infos(payloads)
                self._take(out, 0, self.local.stop, new, objects, rest)
        except BaseException as e:
            self._interrupted("step", e)
            raise
        return out

    def collect(self, out: StepInfos) -> None:
        """`step_wait`'s second part: wait for every worker's reply and record its envs'
        infos in ``out``; raises `SubEnvError` if any env of the step raised."""
        try:
            for w in self.workers:
                status, payload = self._reply(w)
                if status == ERROR:
                    self._errors += [(e, w.proc.pid) for e in payload]
                elif payload is None:  # the usual step: every info in its row, nothing else
                    self._take(out, w.start, w.stop, None, None, None)
                else:
                    self._take(out, w.start, w.stop, *payload)
        except BaseException as e:
            self._interrupted("step", e)
            raise
        self._raise_errors()

    def _take(self, out: StepInfos, start: int, stop: int, new, objects, rest) -> None:
        """Record envs ``start..stop - 1``'s infos in ``out``: each env's schema (by the
        id in its row) and object values, or its payload that fits none."""
        if new:
            for sid, sig in new.items():
                self.schemas[sid] = self.registry.get(sig)
        ids = self._ids
        schemas = self.schemas
        if not (objects or rest):  # the usual step: every info in its row, no objects
            self.info_counts[0] += stop - start
            for i in range(start, stop):
                out.schemas[i] = schemas[ids[i]]
            return
        kept = len(rest) if rest else 0
        self.info_counts[0] += stop - start - kept
        self.info_counts[1] += kept
        for i in range(start, stop):
            if rest and i in rest:
                out.payloads[i] = rest[i]
            else:
                out.schemas[i] = schemas[ids[i]]
                if objects and i in objects:
                    out.objects[i] = objects[i]

    # -------------------------------------------------------------- commands
    def run(self, op: str, per_env: dict[int, Any]) -> dict[int, Any]:
        """Run `EnvGroup.execute` command ``op`` on the envs of ``per_env`` (index ->
        argument) wherever they live; returns index -> result, in index order."""
        self._check_usable()
        if self._pending:
            raise RuntimeError(f"{op}: a step is pending (step_async without step_wait)")
        bad = [i for i in per_env if not 0 <= i < self.n_envs]
        if bad:
            raise IndexError(f"env indices {bad} out of range for {self.n_envs} envs")
        ctl = self.bufs.control
        busy = []
        for w in self.workers:
            mine = {i: a for i, a in per_env.items() if w.start <= i < w.stop}
            if mine:
                ctl[w.base + CMD] = CALL
                w.cmd.post()  # before the send: a large argument fills the pipe until read
                w.conn.send_bytes(cloudpickle.dumps((op, mine)))
                busy.append(w)
        mine = {i: a for i, a in per_env.items() if i < self.local.stop}
        with self._in_step(op):
            results, errors = self.local.execute(op, mine)
            self._errors += [(e, os.getpid()) for e in errors]
            for w in busy:
                status, payload = self._reply(w)
                if status == ERROR:
                    self._errors += [(e, w.proc.pid) for e in payload]
                else:
                    results.update(payload)
        self._raise_errors()
        return {i: results[i] for i in sorted(results)}

    @contextlib.contextmanager
    def _in_step(self, what: str):
        """Marks the pool broken if ``what`` is interrupted before every reply is in
        (KeyboardInterrupt, a dead worker): the processes are out of step after that."""
        try:
            yield
        except BaseException as e:
            self._interrupted(what, e)
            raise

    def _interrupted(self, what: str, e: BaseException) -> None:
        if self._broken is None:
            self._broken = SubEnvError(
                f"a {what} was interrupted ({type(e).__name__}) before every worker replied; "
                "close this vector env and make a new one", -1, None,
            )  # fmt: skip

    # --------------------------------------------------------------- replies
    def _reply(self, w: WorkerHandle) -> tuple[int, Any]:
        check = self._checkers.get(w.index)
        if check is None:
            check = self._checkers[w.index] = self._checker(w)
        return w.reply(self.bufs, self.spin_s, self.poll_s, check, self.gate)

    def _checker(self, w: WorkerHandle) -> Callable[..., None]:
        """``check(wait_s=0.0)``: raises (and marks the pool broken) if ``w`` died."""

        def check(wait_s: float = 0.0) -> None:
            err = w.death(wait_s)
            if err is not None:
                self._broken = err
                raise err

        return check

    def _check_usable(self) -> None:
        if self.closed:
            raise gym.error.ClosedEnvironmentError("the vector env is closed")
        if self._broken is not None:
            raise self._broken

    def _raise_errors(self) -> None:
        if not self._errors:
            return
        errors, self._errors = sorted(self._errors, key=lambda e: e[0].index), []
        report, pid = errors[0]
        where = "the main process" if pid == os.getpid() else f"worker process {pid}"
        more = f" (and {len(errors) - 1} more env(s): {[e.index for e, _ in errors[1:]]})"
        msg = f"env {report.index} raised {report.text} in {where}"
        msg += more if len(errors) > 1 else ""
        if pid != os.getpid() and report.trace:
            msg += f"\n--- traceback in the worker ---\n{report.trace}"
        kind = SubEnvAttributeError if isinstance(report.exc, AttributeError) else SubEnvError
        raise kind(msg, report.index, pid) from report.exc

    # ----------------------------------------------------------------- close
    def close(self, timeout_s: float = 10.0) -> None:
        """Ask every worker to close its envs and exit, reap it (terminate, then kill,
        one that does not), then close the main process's envs. Idempotent."""
        if self.closed:
            return
        self.closed = True
        ctl = self.bufs.control if hasattr(self, "bufs") else None
        for w in self.workers:
            w.ask_to_close(ctl)
        for w in self.workers:
            w.reap(timeout_s)
        if self.local is not None:
            self.local.close()

    def __del__(self) -> None:
        if not getattr(self, "closed", True):
            self.close(timeout_s=1.0)


def _build(fn: Callable[[], gym.Env], index: int) -> gym.Env:
    try:
        return fn()
    except Exception as e:
        raise SubEnvError(f"env {index} could not be built: {type(e).__name__}: {e}", index,
                          os.getpid()) from e  # fmt: skip
