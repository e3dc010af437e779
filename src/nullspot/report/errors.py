"""Errors of the run report."""

from __future__ import annotations

from ..atomic import OutputError
from ..errors import NullspotError


class ReportError(NullspotError, RuntimeError):
    """Nothing at the given path could be analysed, so no report is written."""


#: The report file could not be written (the previous file, if any, is left as it was): the one
#: output error of :mod:`nullspot.atomic`, under the name the report package has always exported.
ReportWriteError = OutputError
