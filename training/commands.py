"""The command line that made a result: one helper for every tool and every run folder.

Each tool writes the command that produced its output (``command.txt``, report
headers), and the grid writes, into every run folder, the `training.tools.train`
command that reproduces that run alone. All of them are built here, quoted with
`shlex` so that they can be pasted back into a shell.
"""

from __future__ import annotations

import shlex
import sys
from collections.abc import Sequence


def command_line(module: str, argv: Sequence[object] | None = None) -> str:
    """``python -m <module> <argv...>``, shell-quoted.

    Args:
        module: the module run with ``python -m`` (e.g. ``"training.tools.train"``).
        argv: its arguments (converted with `str`); None: this process's own
            (``sys.argv[1:]``), for a tool's ``main(argv=None)``.
    """
    args = sys.argv[1:] if argv is None else argv
    return shlex.join(["python", "-m", module, *(str(a) for a in args)])


def process_command_line() -> str:
    """This process's command line as typed (``python <argv...>``), shell-quoted.

    For library calls that were not given the command of the tool that made them.
    """
    return shlex.join(["python", *sys.argv])
