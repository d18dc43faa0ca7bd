"""What every training tool's command line shares: its parser and its one-line errors."""

from __future__ import annotations

import argparse
from typing import NoReturn

from training.config import ConfigError


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """The module docstring as written, and every option's default in its help."""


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
