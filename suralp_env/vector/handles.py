"""The main process's handle on one worker process of a `suralp_env.vector` pool.

A `WorkerHandle` starts the process (`worker.worker_main`) with its envs'
constructors, reads the spaces it reports at start-up, reads each reply it posts
(from the shared blob buffer or, when larger, the pipe), says whether it died
(and how), and ends it on `close`: asked first, then terminated, then killed,
and reaped in every case. Also here: how the envs are split into groups, one
per process (`group_sizes`), and how many cores this process may use.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Callable
from typing import Any

import cloudpickle

from suralp_env.vector.buffers import BLOB_LEN, CMD, CMD_SEQ, CTL_STRIDE, RES_SEQ, STATUS
from suralp_env.vector.channel import LoadGate, Signal
from suralp_env.vector.errors import SubEnvError, worker_error
from suralp_env.vector.worker import CLOSE, PIPE, worker_main


def usable_cores() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def group_sizes(n_envs: int, n_procs: int) -> list[int]:
    """Envs per process, main process first: as even as possible, the main process's
    share the smallest."""
    base, extra = divmod(n_envs, n_procs)
    return [base + (1 if p >= n_procs - extra else 0) for p in range(n_procs)]


class WorkerHandle:
    """Worker ``index``, stepping envs ``start .. stop - 1`` (see the module doc)."""

    def __init__(self, index, start, stop, proc, conn, cmd: Signal, res: Signal) -> None:
        self.index, self.start, self.stop = index, start, stop
        self.proc, self.conn, self.cmd, self.res = proc, conn, cmd, res
        self.base = index * CTL_STRIDE

    @classmethod
    def launch(
        cls, ctx, index: int, start: int, env_fns: list, bufs, mode: str, spin_s: float,
        gate: LoadGate | None, info_schemas: bool,
    ) -> WorkerHandle:  # fmt: skip
        """Start worker ``index`` on ``env_fns`` (envs ``start, start + 1, ...``)."""
        stop = start + len(env_fns)
        blob = cloudpickle.dumps(list(env_fns))
        cmd_sem, res_sem = ctx.Semaphore(0), ctx.Semaphore(0)
        here, there = ctx.Pipe()
        proc = ctx.Process(
            target=worker_main,
            name=f"suralp_env.vector worker {index} (envs {start}-{stop - 1})",
            args=(
                index,
                start,
                blob,
                bufs,
                cmd_sem,
                res_sem,
                there,
                mode,
                spin_s,
                gate,
                info_schemas,
            ),
            daemon=True,
        )
        proc.start()
        there.close()
        ctl, base = bufs.control, index * CTL_STRIDE
        cmd, res = Signal(ctl, cmd_sem, base + CMD_SEQ), Signal(ctl, res_sem, base + RES_SEQ)
        return cls(index, start, stop, proc, here, cmd, res)

    @property
    def label(self) -> str:
        envs = (
            f"env {self.start}"
            if self.stop - self.start == 1
            else (f"envs {self.start}-{self.stop - 1}")
        )
        return f"{envs} (worker process {self.proc.pid})"

    def spaces(self, poll_s: float, check: Callable[[], None]) -> list:
        """The (observation space, action space) of each of its envs, as the worker
        reports them once it has built them. ``check(wait_s=0.0)`` raises if the
        process died (waiting up to ``wait_s`` for it to end): it runs every ``poll_s``
        of waiting and on a broken pipe. Raises `SubEnvError` if an env could not be
        built."""
        while not self.conn.poll(poll_s):
            check()
        try:
            kind, data = self.conn.recv()
        except EOFError:
            check(5.0)
            raise
        if kind == "error":
            raise worker_error(data, self.proc.pid)
        return data

    def reply(
        self, bufs, spin_s: float, poll_s: float, check: Callable[[], None],
        gate: LoadGate | None,
    ) -> tuple[int, Any]:  # fmt: skip
        """Wait for the worker's next reply; returns (status, unpickled payload or None).
        ``check``: as in `spaces`."""
        self.res.wait(spin_s, poll_s, check, gate)
        ctl = bufs.control
        status, size = ctl[self.base + STATUS], ctl[self.base + BLOB_LEN]
        if size == 0:
            return status, None
        if size == PIPE:
            try:
                data = self.conn.recv_bytes()
            except (EOFError, OSError):
                check(5.0)
                raise
            return status, pickle.loads(data)
        return status, pickle.loads(bufs.blob(self.index)[:size])

    def death(self, wait_s: float = 0.0) -> SubEnvError | None:
        """The error to raise if the process has ended (waiting up to ``wait_s`` for
        it to), else None."""
        self.proc.join(wait_s)
        if self.proc.exitcode is None:
            return None
        code = self.proc.exitcode
        how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        return SubEnvError(
            f"{self.label} died ({how}); close this vector env and make a new one", self.start,
            self.proc.pid,
        )  # fmt: skip

    def ask_to_close(self, control) -> None:
        """Post `CLOSE` if the process is still running (``control``: the shared block)."""
        if self.proc.exitcode is None and control is not None:
            control[self.base + CMD] = CLOSE
            self.cmd.post()

    def reap(self, timeout_s: float) -> None:
        """Wait ``timeout_s`` for the process to exit, then terminate it, then kill it;
        release the pipe and the process object."""
        self.proc.join(timeout_s)
        if self.proc.exitcode is None:
            self.proc.terminate()
            self.proc.join(2.0)
        if self.proc.exitcode is None:
            self.proc.kill()
            self.proc.join()
        self.conn.close()
        self.proc.close()
