"""What every fleet command line shares: one-line errors and checked argument types.

:class:`OneLineParser` reports a bad argument as one line on stderr,
``PROG: error: MESSAGE (see PROG --help)``, and exits 2, instead of argparse's
usage block; its sub-parsers do the same. The types turn a bad value into that
line: :func:`positive_float`, :func:`nonnegative_float`, :func:`finite_float`,
:func:`positive_int` and :func:`fleet_id` (a key-expression chunk).
"""

from __future__ import annotations

import argparse
import math
import re
from typing import NoReturn

__all__ = ["OneLineParser", "finite_float", "fleet_id", "nonnegative_float", "positive_float", "positive_int"]

EXIT_BAD_INPUT = 2
_FLEET_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def finite_float(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    value = finite_float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def fleet_id(text: str) -> str:
    """A fleet id: 1 to 64 letters, digits, '-' or '_' (one chunk of a key expression, no wildcard)."""
    if not _FLEET_ID.match(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a fleet id (1-64 letters, digits, '-' or '_')")
    return text
