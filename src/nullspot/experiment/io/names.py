"""Fields that Asylum sweep scripts write into file names.

``Tune_LaserSweep_X25000_DCp0p000V_L1000nN_0025.txt``: ``_X<nm>`` is the detection position in
nm, ``_L<load>nN`` the applied load (``p`` as decimal point), the trailing ``_<digits>`` the sweep
index (the row of the sweep log).
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["index_from_name", "load_from_name", "position_from_name"]

_X_RE = re.compile(r"_X(-?\d+)(?=_|\.|$)")
_L_RE = re.compile(r"_L(\d+(?:p\d+)?)nN", re.IGNORECASE)
_IDX_RE = re.compile(r"_(\d+)$")


def position_from_name(name: str | Path) -> float | None:
    """Detection position in µm from an ``_X<nm>_`` field of the file name (None if absent)."""
    m = _X_RE.search(Path(name).name)
    return None if m is None else int(m.group(1)) / 1000.0


def index_from_name(name: str | Path) -> int | None:
    """Sweep index from the trailing ``_<digits>`` of the file stem (row of the log)."""
    m = _IDX_RE.search(Path(name).stem)
    return None if m is None else int(m.group(1))


def load_from_name(name: str | Path) -> float | None:
    """Applied load in nN from an ``_L<load>nN`` field (``p`` as decimal point), None if absent."""
    m = _L_RE.search(str(name))
    return None if m is None else float(m.group(1).replace("p", "."))
