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

import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import NullspotError

__all__ = ["AnalysisError", "DataFormatError", "DataWarning", "recorded_data_warnings"]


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


@contextmanager
def recorded_data_warnings() -> Iterator[list[str]]:
    """Collect the :class:`DataWarning` messages raised inside the block (each once, in order)
    into the yielded list, so a caller can report them; other warnings pass through unchanged."""
    msgs: list[str] = []
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always", DataWarning)
        try:
            yield msgs
        finally:
            msgs.extend(dict.fromkeys(str(w.message) for w in rec if issubclass(w.category, DataWarning)))
    for w in rec:
        if not issubclass(w.category, DataWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
