"""Errors of the run report."""

from __future__ import annotations

from ..errors import NullspotError


class ReportError(NullspotError, RuntimeError):
    """Nothing at the given path could be analysed, so no report is written."""


class ReportWriteError(NullspotError, OSError):
    """The report file could not be written (the previous file, if any, is left as it was)."""
