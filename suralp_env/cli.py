"""What every command-line tool of the project shares: its parser, argument types, errors.

The tools live in each package's ``tools/`` subpackage; this module is plain
library code (no entry point) so that tools of every package above
`suralp_env` can use it:

- `parser` makes an `argparse.ArgumentParser` whose ``prog`` is the command a user
  types (``python -m wrappers.tools.soak``) and whose help keeps the module
  docstring's layout and shows every option's default;
- `positive_int`, `positive_float`, `fraction`, `float_range` are argument types
  that turn a user's mistake into a one-line usage error (exit status 2);
- `user_errors` turns the `ValueError` a library raises for a bad setting into
  the same one-line error instead of a traceback;
- `command_line` is the command that reproduces a run, for results files.
"""

from __future__ import annotations

import argparse
import contextlib
import shlex
import sys
from collections.abc import Iterator, Sequence

__all__ = [
    "HelpFormatter",
    "command_line",
    "float_range",
    "fraction",
    "parser",
    "positive_float",
    "positive_int",
    "user_errors",
]


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """Keeps the description's line breaks and appends each option's default.

    Defaults there is nothing to say about (None, a flag's False) are left out: such
    options say in words what happens without them ("the preset's", "skip the GIF").
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def parser(module: str, doc: str | None) -> argparse.ArgumentParser:
    """A parser for ``python -m <module>`` described by the module's docstring ``doc``."""
    return argparse.ArgumentParser(
        prog=f"python -m {module}", description=doc, formatter_class=HelpFormatter
    )


def positive_int(text: str) -> int:
    """Argument type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """Argument type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return value


def fraction(text: str) -> float:
    """Argument type: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {value}")
    return value


def float_range(ap: argparse.ArgumentParser, name: str, pair: Sequence[float] | None) -> None:
    """Usage error unless ``pair`` (an ``nargs=2`` option's value) is finite with LO <= HI."""
    if pair is None:
        return
    lo, hi = (float(v) for v in pair)
    if not (abs(lo) < float("inf") and abs(hi) < float("inf") and lo <= hi):
        ap.error(f"{name} needs finite LO <= HI, got {lo:g} {hi:g}")


@contextlib.contextmanager
def user_errors(ap: argparse.ArgumentParser) -> Iterator[None]:
    """Report a `ValueError` raised for a user's setting as a one-line usage error.

    Library code raises `ValueError` (and its subclasses, such as the estimator's
    `ConfigError`) with a message naming the bad value; inside this block that
    message becomes ``prog: error: ...`` with exit status 2, as argparse reports its
    own errors. Anything else still raises with its traceback: it is a bug.
    """
    try:
        yield
    except ValueError as exc:
        ap.error(str(exc))


def command_line(module: str, argv: Sequence[str] | None = None) -> str:
    """The shell command that reruns ``python -m <module>`` with ``argv`` (default: sys.argv)."""
    args = list(sys.argv[1:] if argv is None else argv)
    return shlex.join(["python", "-m", module, *args])
