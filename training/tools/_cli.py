"""What training's tools add to the project's command-line helpers (`suralp_env.cli`).

`parser` is `suralp_env.cli.parser` with a help formatter that leaves out the
defaults there is nothing to say about (None, a flag's False): training's
options often default to "the preset's" or "the config's", which their help
says in words. `fail` reports a user's mistake as argparse does (usage, then
one ``prog: error: ...`` line, exit status 2), and `USER_ERRORS` are the
exceptions that mean such a mistake.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

from suralp_env.cli import HelpFormatter as ProjectHelpFormatter
from training.config import ConfigError


class HelpFormatter(ProjectHelpFormatter):
    """`suralp_env.cli.HelpFormatter` without ``(default: None)`` / ``(default: False)``."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


USER_ERRORS = (ConfigError, FileNotFoundError, NotADirectoryError)
"""Exceptions that mean the user asked for something wrong (a bad config key, a missing
run folder): reported by `fail`, without a traceback."""


def parser(module: str, description: str | None) -> argparse.ArgumentParser:
    """An argument parser for ``python -m <module>`` with `HelpFormatter`."""
    return argparse.ArgumentParser(
        prog=f"python -m {module}", description=description, formatter_class=HelpFormatter
    )


def fail(ap: argparse.ArgumentParser, error: BaseException | str) -> NoReturn:
    """A usage error: ``<prog>: error: <message>``, exit status 2, no traceback."""
    ap.error(str(error))
