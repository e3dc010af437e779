"""The laser-sweep log: a CSV with one row per detection position (row *i* belongs to the tune
``…_000i``), written by the sweep script beside the tunes."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Mapping, Sequence

from ..errors import DataFormatError
from .note import format_value
from .text import read_text, split_lines

__all__ = ["LOG_COLUMNS", "find_log", "read_log", "write_log"]

LOG_COLUMNS = ("position_x_um", "dc_bias_V", "load_nN", "setpoint_V", "invols_m_per_V",
               "resonance_freq_Hz", "q_factor", "image_path", "timestamp")
_LOG_NUMERIC = ("position_x_um", "dc_bias_V", "load_nN", "setpoint_V", "invols_m_per_V",
                "resonance_freq_Hz", "q_factor")


def find_log(folder: str | Path) -> Path | None:
    """The sweep log in ``folder`` (a ``*log*.csv``), or None."""
    logs = sorted(Path(folder).glob("*[Ll]og*.csv"))
    return logs[0] if logs else None


def read_log(path: str | Path):
    """Read a laser-sweep log CSV into a ``pandas.DataFrame`` indexed by row (= sweep index).

    Numeric columns (``position_x_um``, ``load_nN``, ``invols_m_per_V``, …) are parsed as floats;
    a non-numeric cell or a ragged row raises :class:`DataFormatError` naming file and line. The
    ``resonance_freq_Hz``/``q_factor`` columns are kept but never used by the analysis (in the
    published sample they hold the tune window start, not the resonance). Column ``_line`` holds
    each row's line number in the file; ``attrs["source"]`` the path.
    """
    import pandas as pd

    path = Path(path)
    rows = list(csv.reader(split_lines(read_text(path, "log"))))
    while rows and not any(c.strip() for c in rows[-1]):
        rows.pop()
    if not rows:
        raise DataFormatError("empty log file", path)
    header = [h.strip() for h in rows[0]]
    if "position_x_um" not in header and not any(h in header for h in _LOG_NUMERIC):
        raise DataFormatError(f"no known log columns in the header (expected {', '.join(LOG_COLUMNS)})",
                              path, 1)
    if len(set(header)) != len(header):
        raise DataFormatError("duplicate column names in the header", path, 1)
    records = []
    for ln, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise DataFormatError(f"row has {len(row)} cells, the header has {len(header)}", path, ln)
        rec = {}
        for h, c in zip(header, row):
            c = c.strip()
            if h in _LOG_NUMERIC:
                try:
                    rec[h] = float(c) if c else float("nan")
                except ValueError:
                    raise DataFormatError(f"column {h!r}: non-numeric cell {c[:20]!r}", path, ln) from None
            else:
                rec[h] = c
        rec["_line"] = ln
        records.append(rec)
    if not records:
        raise DataFormatError("log has a header but no rows", path)
    df = pd.DataFrame.from_records(records)
    df.attrs["source"] = str(path)
    return df


def write_log(path: str | Path, rows: Sequence[Mapping]) -> Path:
    """Write a sweep log CSV with the standard columns (missing ones left empty), atomically."""
    import io

    from ...atomic import write_atomic

    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(LOG_COLUMNS)
    for r in rows:
        w.writerow([format_value(r[c]) if c in r and not isinstance(r[c], str) else r.get(c, "")
                    for c in LOG_COLUMNS])
    return write_atomic(Path(path), buf.getvalue(), option="log")
