"""What every training tool's command line shares: its parser and its one-line errors."""

from __future__ import annotations

import argparse
from typing import NoReturn

from training.config import ConfigError


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """The module docstring as written, and each option's default in its help.

    ``(default: X)`` is appended unless the help already states its default or
    there is none to state (None, a flag's False, a positional argument).
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            "(default" in text
            or not action.option_strings
            or default is None
            or default is False
            or default is argparse.SUPPRESS
        ):
            return text
        return f"{text} (default: %(default)s)"


USER_ERRORS = (ConfigError, FileNotFoundError, NotADirectoryError)
"""Exceptions that mean the user asked for something wrong (bad key, missing run folder):
reported in one line, without a traceback."""


def parser(module: str, description: str | None) -> argparse.ArgumentParser:
    """An argument parser for ``python -m <module>`` with `HelpFormatter`."""
    return argparse.ArgumentParser(
        prog=f"python -m {module}", description=description, formatter_class=HelpFormatter
    )


def fail(ap: argparse.ArgumentParser, error: BaseException | str) -> NoReturn:
    """Exit with status 2 and one line, ``<prog>: error: <message>`` (no usage, no traceback)."""
    ap.exit(2, f"{ap.prog}: error: {error}\n")
