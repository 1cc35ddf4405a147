"""Command-line errors of every executable: one line naming what is wrong, and an exit status.

A bad command line ends with exit status 2 (1 when an input file is missing) and a single line
``prog: error: ...`` on stderr, never a traceback: argparse's own errors included (its usage
block is left to ``--help``). Output paths are checked before any work starts, so a run never
fails at its end because its output cannot be written.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from suture_planner.core.errors import InvalidInputError

EXIT_MISSING_INPUT = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class CommandLineError(Exception):
    """A problem with the command line, said in one line, with the exit status it ends with."""

    def __init__(self, message: str, status: int = EXIT_USAGE) -> None:
        super().__init__(message)
        self.status = status


class OneLineArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (the usage is in --help)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def number(kind: type = float, minimum: float | None = None, above: float | None = None
           ) -> Callable[[str], float]:
    """An argparse type: a finite ``kind`` that is >= ``minimum`` or > ``above``."""
    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a{'n integer' if kind is int else ' number'}"
                                             f", got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum:g}, got {text}")
        if above is not None and value <= above:
            raise argparse.ArgumentTypeError(f"must be > {above:g}, got {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its own messages
    return parse


def input_path(path: str | Path, what: str) -> Path:
    """An input file or directory that must exist (else exit status 1)."""
    path = Path(path)
    if not path.exists():
        raise CommandLineError(f"{what} {path} does not exist", EXIT_MISSING_INPUT)
    return path


def new_output_path(path: str | Path, what: str, suffixes: Sequence[str] = (),
                    overwrite: bool = False, create_parents: bool = False) -> Path:
    """An output file or directory that can be created: its suffix is one of ``suffixes`` (if
    given), it does not exist (unless ``overwrite`` and it is a file) and its directory exists
    (or, with ``create_parents``, can be made) and is writable."""
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise CommandLineError(f"{what} {path} must end in {' or '.join(suffixes)}")
    if path.exists() and not (overwrite and path.is_file()):
        raise CommandLineError(f"{what} {path} exists already; choose a new path "
                               "(nothing is overwritten)")
    parent = path.absolute().parent
    existing = next(p for p in (parent, *parent.parents) if p.exists())
    if not existing.is_dir():
        raise CommandLineError(f"{what} {path}: {existing} is not a directory")
    if existing != parent and not create_parents:
        raise CommandLineError(f"{what} {path}: directory {parent} does not exist")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CommandLineError(f"{what} {path}: directory {existing} is not writable")
    return path


def print_error(prog: str, error: BaseException) -> int:
    """Print ``error`` as one line ``prog: error: ...``; return the exit status it ends with.

    A missing input file (FileNotFoundError, an InvalidInputError saying "file not found")
    ends with 1; every other command-line, input or file error with 2.
    """
    if isinstance(error, CommandLineError):
        status, message = error.status, str(error)
    elif isinstance(error, FileNotFoundError):
        status, message = EXIT_MISSING_INPUT, f"{error.strerror}: {error.filename}"
    elif isinstance(error, OSError):
        status, message = EXIT_USAGE, f"{error.strerror or error}: {error.filename or ''}"
    else:
        missing = isinstance(error, InvalidInputError) and "file not found" in error.reason
        status, message = (EXIT_MISSING_INPUT if missing else EXIT_USAGE), str(error)
    print(f"{prog}: error: {' '.join(message.split())}", file=sys.stderr)
    return status


#: What report_errors turns into one line: bad input and files, never a bug's exception.
REPORTED_ERRORS = (CommandLineError, InvalidInputError, OSError)


def report_errors(prog: str, body: Callable[[], int]) -> int:
    """Run ``body``; a command-line, input or file error ends it with one line and a status."""
    try:
        return body()
    except REPORTED_ERRORS as error:
        return print_error(prog, error)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
