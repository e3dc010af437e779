"""Errors and warnings of the experiment analysis.

Every problem with a user's file is a :class:`DataFormatError` whose message names the file and,
where there is one, the line; problems that should not stop the rest of a sweep from being
analysed are :class:`DataWarning` warnings and the file is reported in ``skipped``.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import NullspotError


class DataFormatError(NullspotError, ValueError):
    """An instrument file (tune, image, log, table) is malformed or inconsistent."""

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        where = ""
        if path is not None:
            where = f"{Path(path).name}"
            if line is not None:
                where += f", line {line}"
            where += ": "
        super().__init__(where + message)


class AnalysisError(NullspotError, ValueError):
    """The data are readable but do not support the requested analysis (e.g. too few positions)."""


class DataWarning(UserWarning):
    """A recoverable problem: a file skipped, a note line ignored, a log column not trusted."""
