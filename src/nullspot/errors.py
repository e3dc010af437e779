"""The base errors of nullspot and the parameter checks every validated object uses.

Every error a user can provoke is a :class:`NullspotError`; each also subclasses the built-in it
refines (``ValueError`` for bad input, ``RuntimeError`` for a failure) so that generic code can
catch it. Errors of one concept live beside it and subclass these: e.g.
:class:`nullspot.solver.FrequencyRangeError` (a :class:`ParameterError`) and
:class:`nullspot.resonance.ResonanceNotFoundError` (``RuntimeError``). Messages name the
parameter as the user typed it, the value received and the valid range.
"""

from __future__ import annotations

import math


class NullspotError(Exception):
    """Base class of all errors raised deliberately by nullspot."""


class ParameterError(NullspotError, ValueError):
    """A model parameter is missing, not finite, or outside its valid range."""


def check_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise :class:`ParameterError` if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return v


def check_range(
    name: str,
    value: float,
    low: float | None = None,
    high: float | None = None,
    *,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    unit: str = "",
    allow_inf: bool = False,
) -> float:
    """Validate that ``value`` is a real number inside [low, high] (bounds optional)."""
    if allow_inf:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{name} must be a number, got {value!r}") from None
        if math.isnan(v):
            raise ParameterError(f"{name} must not be NaN")
    else:
        v = check_finite(name, value)
    lo_ok = low is None or (v >= low if low_inclusive else v > low)
    hi_ok = high is None or (v <= high if high_inclusive else v < high)
    if not (lo_ok and hi_ok):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        lb = "[" if (low is not None and low_inclusive) else "("
        rb = "]" if (high is not None and high_inclusive) else ")"
        u = f" {unit}" if unit else ""
        raise ParameterError(f"{name} = {v:g}{u} is outside the valid range {lb}{lo}, {hi}{rb}{u}")
    return v
