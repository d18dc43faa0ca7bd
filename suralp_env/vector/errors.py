"""Errors of a `suralp_env.vector` env: what crosses processes, what the caller sees."""

from __future__ import annotations

import pickle
import traceback
from dataclasses import dataclass


@dataclass
class ErrorReport:
    """An exception raised by env ``index`` (picklable: ``exc`` is None when the
    exception itself does not pickle; ``text`` and ``trace`` always survive)."""

    index: int
    text: str
    trace: str
    exc: BaseException | None = None

    @classmethod
    def capture(cls, index: int, exc: BaseException, picklable: bool) -> ErrorReport:
        text = f"{type(exc).__name__}: {exc}"
        keep: BaseException | None = exc
        if picklable:
            try:
                pickle.loads(pickle.dumps(exc))
            except Exception:
                keep = None
        return cls(index, text, traceback.format_exc(), keep)


class SubEnvError(RuntimeError):
    """An env of a vector env failed. ``index``: the env; ``pid``: the process that
    stepped it. The env's own exception, when it could cross processes, is the
    ``__cause__``; the worker's traceback is in the message."""

    def __init__(self, message: str, index: int, pid: int | None) -> None:
        super().__init__(message)
        self.index, self.pid = index, pid


class SubEnvAttributeError(SubEnvError, AttributeError):
    """A `SubEnvError` whose cause is an `AttributeError` (so ``except AttributeError``,
    e.g. SB3's ``has_attr``, works as with in-process envs)."""


def worker_error(report: ErrorReport, pid: int | None) -> SubEnvError:
    """The `SubEnvError` of a worker's `ErrorReport` (``pid``: the worker's process)."""
    err = SubEnvError(
        f"env {report.index} raised {report.text} in worker process {pid}\n"
        f"--- traceback in the worker ---\n{report.trace}",
        report.index, pid,
    )  # fmt: skip
    err.__cause__ = report.exc
    return err
