"""Asylum wave notes: ``"key: value\\rkey: value…"`` ↔ dict (numbers as numbers).

Values are written with round-trip precision (``repr``; Igor's ``NaN``/``inf``) so that what
:func:`parse_note` reads back equals what :func:`format_note` was given; the same number format
serves every writer of instrument files (tunes, logs).
"""

from __future__ import annotations

import math
import re
from typing import Mapping

import numpy as np

from ...errors import ParameterError

__all__ = ["format_note", "format_value", "parse_note"]


def _number(text: str):
    """``text`` as int or float when it is a number (Igor's NaN/inf included), else the string."""
    t = text.strip()
    if re.fullmatch(r"[+-]?\d+", t):
        return int(t)
    try:
        v = float(t)
    except ValueError:
        return t
    return v


def parse_note(note: str) -> dict:
    """``"key: value\\rkey: value…"`` → dict; values that are numbers become int/float."""
    out: dict = {}
    for item in re.split(r"\r\n|\r|\n", note):
        if not item.strip() or ":" not in item:
            continue
        key, _, value = item.partition(":")
        key = key.strip()
        if key:
            out[key] = _number(value)
    return out


def format_value(v) -> str:
    """One value as instrument files write it: ints as ints, floats round-trip, NaN/inf as Igor."""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "NaN"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    return str(v)


def format_note(note: Mapping) -> str:
    """Inverse of :func:`parse_note` (CR-separated ``key: value`` items)."""
    parts = []
    for k, v in note.items():
        k = str(k)
        if ":" in k or "\r" in k or "\n" in k:
            raise ParameterError(f"note key {k!r} may not contain ':' or line breaks")
        s = format_value(v)
        if "\r" in s or "\n" in s:
            raise ParameterError(f"note value of {k!r} may not contain line breaks")
        parts.append(f"{k}: {s}")
    return "\r".join(parts) + ("\r" if parts else "")
