"""The worker process of a `suralp_env.vector` pool: builds its envs, then serves commands.

Protocol (one worker, see `channel` and `buffers` for the pieces):

1. start-up, over the pipe: the worker sends ``("ready", [spaces of each env])``
   or ``("error", ErrorReport)`` if an env could not be built;
2. then, for every command: the main process writes the command (and for
   `STEP` the actions into shared memory, for `CALL` a pickled
   ``(op, {index: argument})`` into the pipe) and posts the command signal;
   the worker runs it, writes the reply status and its pickled payload (into
   its shared blob buffer, or after the signal into the pipe when larger than
   the buffer; nothing when there is nothing to pickle) and posts the reply signal.

A step writes each env's info into its info row when a schema fits
(`suralp_env.vector.infos`, the schema's id in ``info_ids``); its payload is
then ``(new schemas' signatures, object values, infos that fit no schema)``
(`EnvGroup.encode_infos`), or None when all three are empty, which is the
usual step. A reply with status `ERROR` carries the list of `ErrorReport`.

The worker ignores SIGINT (a Ctrl-C stops the main process, whose `close` ends
the workers) and exits by itself when its parent process disappears (it checks
while blocked on the command signal).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal

import cloudpickle

from suralp_env.vector.buffers import (
    BLOB_LEN,
    CMD,
    CMD_DTYPE,
    CMD_SEQ,
    CTL_STRIDE,
    RES_SEQ,
    STATUS,
    SharedBuffers,
)
from suralp_env.vector.channel import LoadGate, Signal
from suralp_env.vector.errors import ErrorReport
from suralp_env.vector.infos import InfoEncoder, SchemaRegistry
from suralp_env.vector.runner import EnvGroup

STEP, CALL, CLOSE = 1, 2, 3
"""Commands."""
OK, ERROR = 0, 1
"""Reply status."""
PIPE = -1
"""`BLOB_LEN` of a reply whose payload follows on the pipe."""

_PICKLE = pickle.HIGHEST_PROTOCOL


def encode_reply(ctl, base: int, blob: memoryview, status: int, payload) -> bytes | None:
    """Write a reply's status and payload into the control block and ``blob``; returns
    the pickled payload when it must go over the pipe instead (too large), else None.

    ``payload`` None is sent as length 0 (a step whose infos are all empty sends
    None: the main process rebuilds the empty dicts)."""
    ctl[base + STATUS] = status
    if payload is None:
        ctl[base + BLOB_LEN] = 0
        return None
    data = pickle.dumps(payload, protocol=_PICKLE)
    if len(data) <= len(blob):
        blob[: len(data)] = data
        ctl[base + BLOB_LEN] = len(data)
        return None
    ctl[base + BLOB_LEN] = PIPE
    return data


def worker_main(
    worker: int,
    start: int,
    env_fns: bytes,
    bufs: SharedBuffers,
    cmd_sem,
    res_sem,
    conn,
    mode: str,
    spin_s: float,
    gate: LoadGate | None,
    info_schemas: bool = True,
) -> None:
    """Entry point of worker ``worker`` stepping envs ``start, start + 1, ...``
    (``env_fns``: their constructors, cloudpickled; ``info_schemas``: write step
    infos into the shared info rows, else pickle them all)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()
    envs = []
    try:
        for k, fn in enumerate(cloudpickle.loads(env_fns)):
            try:
                envs.append(fn())
            except Exception as e:
                conn.send(("error", ErrorReport.capture(start + k, e, picklable=True)))
                return
        conn.send(("ready", [(e.observation_space, e.action_space) for e in envs]))
        encoder = None
        if info_schemas:
            registry = SchemaRegistry(bufs.info_bytes)
            encoder = InfoEncoder(bufs.info_rows, bufs.info_ids, registry)
        group = EnvGroup(envs, start, bufs, mode, picklable_errors=True, encoder=encoder)
        _serve(worker, group, bufs, cmd_sem, res_sem, conn, spin_s, gate, parent)
    finally:
        for env in envs:  # on the way out: nothing left to report an error to
            with contextlib.suppress(Exception):
                env.close()


def _serve(worker, group, bufs, cmd_sem, res_sem, conn, spin_s, gate, parent) -> None:
    ctl = bufs.control
    base = worker * CTL_STRIDE
    blob = bufs.blob(worker)
    cmd = Signal(ctl, cmd_sem, base + CMD_SEQ)
    res = Signal(ctl, res_sem, base + RES_SEQ)

    def orphaned() -> None:
        if os.getppid() != parent:
            raise SystemExit(0)

    while True:
        cmd.wait(spin_s, 0.5, orphaned, gate)
        code = ctl[base + CMD]
        if code == STEP:
            payloads, errors = group.step(chr(ctl[base + CMD_DTYPE]))
            if not errors:
                new, objects, rest = group.encode_infos(payloads)
                payloads = (new, objects, rest) if new or objects or rest else None
        elif code == CALL:
            op, per_env = pickle.loads(conn.recv_bytes())
            payloads, errors = group.execute(op, per_env)
        elif code == CLOSE:
            errors = []
            try:
                group.close()
            except Exception as e:
                errors = [ErrorReport.capture(group.start, e, picklable=True)]
            group.envs.clear()  # closed: the caller's `finally` has nothing left to close
            encode_reply(ctl, base, blob, ERROR if errors else OK, errors or None)
            res.post()
            return
        else:
            payloads, errors = None, [ErrorReport(group.start, f"unknown command {code}", "")]
        status, payload = (ERROR, errors) if errors else (OK, payloads)
        try:
            late = encode_reply(ctl, base, blob, status, payload)
        except Exception as e:  # a result that does not pickle: say so, stay alive
            report = ErrorReport.capture(group.start, e, picklable=True)
            report.text += " (while pickling the result to send it back)"
            late = encode_reply(ctl, base, blob, ERROR, [report])
            if code == STEP and payload and payload[0]:  # its new schemas did not get there
                group.encoder.announce.update(payload[0])
        res.post()
        if late is not None:
            conn.send_bytes(late)
