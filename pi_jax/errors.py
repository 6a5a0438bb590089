"""The errors a user sees as one line and exit status 2, and how the command lines say them."""

from __future__ import annotations

import argparse
from typing import NoReturn


class UserError(Exception):
    """Something the user gave cannot be used: a config, a file, a run directory, a checkpoint.

    Raised before anything long runs; every command line prints it as one line and exits 2.
    """


def first_line(error: BaseException) -> str:
    """The first line of an exception's message (its type's name if it has none)."""
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def exit_with_error(parser: argparse.ArgumentParser, message: object) -> NoReturn:
    """Ends a command line with `prog: error: message` on stderr and status 2, as argparse does
    for a bad flag, but in one line (without the usage)."""
    parser.exit(2, f"{parser.prog}: error: {message}\n")
