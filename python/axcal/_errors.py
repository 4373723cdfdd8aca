"""The exceptions of axcal: each carries the file, the line and the message
the command line prints (``axcal: error: <message>``)."""

from __future__ import annotations

from typing import Optional

__all__ = ["AxcalError", "InputError", "OptionsError", "FileError", "CalibrationError"]


class AxcalError(Exception):
    """Base class of axcal's errors.

    Attributes:
        message: the CLI's one-line message, ``FILE:LINE: problem`` for bad input.
        file: the file (or ``<arrays>``, ``<Robot(...)>``) the problem is in, or None.
        line: 1-based line in that file, or None.
        problem: the message without the file and line.
        row: for data given as arrays, the 0-based row (line - 2), else None.
    """

    def __init__(self, message: str, file: Optional[str] = None, line: Optional[int] = None, problem: Optional[str] = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.problem = problem if problem is not None else message
        self.row: Optional[int] = line - 2 if (file == "<arrays>" and line is not None and line >= 2) else None


class InputError(AxcalError, ValueError):
    """Bad input: a robot, a dataset or a study configuration that the CLI would refuse with exit status 2."""


class OptionsError(AxcalError, ValueError):
    """An option out of its range (the CLI's usage errors)."""


class FileError(AxcalError, OSError):
    """A file that cannot be read (the CLI's exit status 1)."""


class CalibrationError(AxcalError):
    """Data that cannot give the answer: a degenerate sweep, parallel chords, an unidentifiable model."""
