"""Errors and warnings of the experiment analysis.

The rule of the package (:mod:`nullspot.errors`): every error subclasses :class:`NullspotError`
and the built-in it refines. Here:

* :class:`DataFormatError` (``ValueError``) — an instrument file is malformed or inconsistent;
  the message names the file and, where there is one, the line.
* :class:`AnalysisError` (``ValueError``) — the data are readable but do not support the
  analysis asked for (too few positions, no two domains, no zero crossing to fit, …).
* a bad argument (an unknown ``projection``, a mask of the wrong shape, a writer's malformed
  input) is the core's :class:`nullspot.errors.ParameterError` (``ValueError``).

No analysis here fails for reasons other than its input, so there is no ``RuntimeError``
subclass; problems that should not stop the rest of a sweep from being analysed are
:class:`DataWarning` warnings and the file is reported in ``skipped``.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import NullspotError

__all__ = ["AnalysisError", "DataFormatError", "DataWarning"]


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
