"""Argument parsing for ``rtc``: the parser class, the usage error, the argument types.

Every type raises ``argparse.ArgumentTypeError`` with the offending text, so
argparse reports ``argument --res: '64y48' is not WIDTHxHEIGHT (e.g. 640x480)``
as the command's one error line.
"""

from __future__ import annotations

import argparse
import pathlib
import re

__all__ = ["PROG", "EXIT_USAGE", "EXIT_ERROR", "EXIT_INTERRUPTED", "UsageError", "Parser",
           "resolution", "positive_int", "non_negative_int", "positive_float", "output_file",
           "OVERWRITE_FIX"]

PROG = "rtc"
EXIT_USAGE = 2
EXIT_ERROR = 1
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A command-line error (reported as one line, exit 2)."""


class Parser(argparse.ArgumentParser):
    """argparse, but errors raise :class:`UsageError` instead of printing usage and exiting."""

    def error(self, message):
        raise UsageError(message)


def resolution(text: str) -> tuple:
    """``"640x480"`` (also ``X``, ``×``, spaces) → ``(640, 480)``; both ≥ 1."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 640x480)")
    return int(m.group(1)), int(m.group(2))


def _integer(text: str, minimum: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < minimum:
        raise argparse.ArgumentTypeError(f"{text!r} must be ≥ {minimum}")
    return v


def positive_int(text: str) -> int:
    """An integer ≥ 1."""
    return _integer(text, 1)


def non_negative_int(text: str) -> int:
    """An integer ≥ 0."""
    return _integer(text, 0)


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < v < float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return v


#: How the command line says "allow replacing" (instead of the API's overwrite=True).
OVERWRITE_FIX = "pass --overwrite to replace it"


def output_file(path, suffix: str, option: str, overwrite: bool):
    """Refuse early what would fail late: wrong suffix, missing folder, a folder, an existing
    file without ``--overwrite``. Returns the absolute path (``pathlib.Path``)."""
    path = pathlib.Path(path).absolute()
    if path.suffix.lower() != suffix:
        raise UsageError(f"{option} {path}: must end in {suffix}")
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder")
    if not path.parent.is_dir():
        raise UsageError(f"{option} {path}: the folder {str(path.parent)!r} does not exist")
    if path.exists() and not overwrite:
        raise UsageError(f"{option} {path}: already exists ({OVERWRITE_FIX})")
    return path
