"""Atomic file output for the report: the one writer lives in :mod:`nullspot.atomic`."""

from __future__ import annotations

from ..atomic import write_atomic

__all__ = ["write_atomic"]
