"""JSON-ready values for the ``to_dict`` of analysis results: a number that is not finite is
``None`` (JSON has no NaN), everything else a plain ``float``."""

from __future__ import annotations

import math

__all__ = ["finite_or_none"]


def finite_or_none(v) -> float | None:
    """``float(v)``, or None when ``v`` is None, NaN or infinite."""
    return None if v is None or not math.isfinite(float(v)) else float(v)
