"""Exceptions that carry a one-line, user-facing message.

The CLI turns every :class:`DronecineError` into ``dronecine: <message>`` on stderr and exit
status 2, so a message must say *what* is wrong and *where* (file, line, option) on one line.
"""

from __future__ import annotations

from pathlib import Path


class DronecineError(Exception):
    """Base class of every error the CLI reports without a traceback."""


class InputError(DronecineError):
    """Bad input data: a missing, malformed or implausible file.

    ``InputError(path, "frame 12 has 5 values for lfemur, expected 3", line=40)`` renders as
    ``path:40: frame 12 has 5 values for lfemur, expected 3``.
    """

    def __init__(self, path: str | Path | None, message: str, line: int | None = None) -> None:
        self.path = None if path is None else str(path)
        self.line = line
        self.reason = message
        where = "" if self.path is None else self.path + (f":{line}" if line is not None else "")
        super().__init__(f"{where}: {message}" if where else message)


class OptionError(DronecineError):
    """A bad command-line option or configuration value."""
