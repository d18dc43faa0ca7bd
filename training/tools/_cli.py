"""What training's tools add to the project's command-line helpers (`suralp_env.cli`).

`parser` is `suralp_env.cli.parser` (re-exported for training's tools). `fail`
reports a user's mistake as argparse does (usage, then one ``prog: error: ...``
line, exit status 2), and `USER_ERRORS` are the exceptions that mean such a
mistake.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

from suralp_env.cli import parser
from training.config import ConfigError

__all__ = ["USER_ERRORS", "fail", "parser"]


USER_ERRORS = (ConfigError, FileNotFoundError, NotADirectoryError)
"""Exceptions that mean the user asked for something wrong (a bad config key, a missing
run folder): reported by `fail`, without a traceback."""


def fail(ap: argparse.ArgumentParser, error: BaseException | str) -> NoReturn:
    """A usage error: ``<prog>: error: <message>``, exit status 2, no traceback."""
    ap.error(str(error))
