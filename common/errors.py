"""User errors and exit statuses, shared by `gesture-daemon` and `gesture-sim` (so it imports
nothing else of this project).

A mistake of the user (a bad flag, config key, file or model) is one line on stderr that
names the key or flag, ``<prog>: <key or flag>: <message>``, and exit status 2, never a
traceback. Everything else that ends a run early is exit status 1, after a stop went out
if the transport was open (docs/SERVICE.md, "Exit statuses").
"""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

EXIT_OK = 0
EXIT_FAILURE = 1  # runtime: the transport cannot open, a crash after the stop, a full disk
EXIT_USAGE = 2  # configuration and usage: refused before anything was sent


class UsageError(ValueError):
    """A bad flag, key or input file. ``what`` names it (``--gain``, ``loop.rate_hz``)."""

    def __init__(self, what: str, message: str) -> None:
        self.what = what
        self.message = message
        super().__init__(f"{what}: {message}" if what else message)


def report(
    error: BaseException | str, prog: str = "gesture-daemon", status: int = EXIT_USAGE
) -> int:
    """Print ``<prog>: <error>`` as one line on stderr and return ``status``."""
    text = " ".join(str(error).split())  # one line, whatever the message held
    print(f"{prog}: {text}", file=sys.stderr, flush=True)
    return status


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line (``prog: argument --x: ...``), exit 2.
    The full usage stays behind ``--help``; subparsers inherit the class."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: {message} (see --help)\n")
