"""Asylum Igor-text tunes: ``IGOR`` / ``WAVES`` / ``BEGIN`` … ``END`` / ``X`` commands.

:func:`read_tune` accepts CR, LF or CRLF line endings, columns in any order, descending sweeps
and a frequency given by ``SetScale/P x`` instead of a column; ``X Note <wave>, "key: value\\r…"``
lines are parsed (:mod:`.note`) into ``attrs["note"]``. :func:`write_tune` writes what Asylum
writes (CR line endings, columns Frequency, Phase, Amp) with round-trip precision.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Mapping, Sequence

import numpy as np

from ...errors import ParameterError
from ..errors import DataFormatError, DataWarning
from .note import format_note, format_value, parse_note
from .text import read_text, split_lines

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["read_tune", "write_tune"]

_FREQ_RE = re.compile(r"freq", re.IGNORECASE)
_AMP_RE = re.compile(r"^(amp|amplitude|mag|magnitude|r)\d*$|amp", re.IGNORECASE)
_PHASE_RE = re.compile(r"phase|^theta", re.IGNORECASE)
_ESC = {"r": "\r", "n": "\n", "t": "\t", '"': '"', "\\": "\\", "'": "'"}


# --------------------------------------------------------------------------------------------
# reading


@dataclass
class _IgorText:
    """What an Igor text file holds: waves (in file order), notes, units and x scalings."""

    columns: dict[str, np.ndarray] = field(default_factory=dict)
    order: list[str] = field(default_factory=list)
    notes: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    xscale: dict[str, tuple[float, float, str]] = field(default_factory=dict)
    first_data_line: int = 1  # line number of the first row of the first data block


def read_tune(path: str | Path) -> xr.Dataset:
    """Read an Asylum Igor-text tune file into a Dataset on the ``frequency`` coordinate (Hz).

    Data variables: ``amplitude`` (units as stored, e.g. V) and ``phase`` (degrees as stored)
    where the file has them, plus any other column under its own name. ``attrs``: ``note`` (dict
    of the ``X Note`` key/values of all waves, numbers as numbers), ``notes`` (per wave),
    ``columns`` (the mapping of roles to column names), ``source`` (path), ``units`` (per wave from
    ``SetScale y``). A descending sweep is returned ascending. Raises :class:`DataFormatError`
    naming file and line for a missing ``IGOR``/``BEGIN``/``END``, ragged rows, non-numeric cells,
    duplicate or non-monotonic frequencies or an empty file; unreadable ``X`` lines only warn.
    """
    import xarray as xr

    path = Path(path)
    parsed = _parse(split_lines(read_text(path)), path)
    fname, freq = _frequency(parsed, path)
    flip = freq.size > 1 and freq[1] < freq[0]
    sl = slice(None, None, -1) if flip else slice(None)
    order, columns, units = parsed.order, parsed.columns, parsed.units
    aname = _pick(order, _AMP_RE, exclude=[fname] if fname else [])
    pname = _pick(order, _PHASE_RE, exclude=[n for n in (fname, aname) if n])
    data = {}
    if aname is not None:
        data["amplitude"] = ("frequency", columns[aname][sl],
                             {"units": units.get(aname, ""), "igor_name": aname})
    if pname is not None:
        data["phase"] = ("frequency", columns[pname][sl],
                         {"units": "deg", "igor_name": pname})
    for c in order:
        if c not in (fname, aname, pname):
            data[c] = ("frequency", columns[c][sl], {"units": units.get(c, ""), "igor_name": c})
    merged: dict = {}
    parsed_notes = {}
    for w, txt in parsed.notes.items():
        parsed_notes[w] = parse_note(txt)
        merged.update(parsed_notes[w])
    ds = xr.Dataset(data, coords={"frequency": ("frequency", freq[sl], {"units": "Hz"})})
    ds.attrs.update({
        "source": str(path), "note": merged, "notes": parsed_notes,
        "columns": {"frequency": fname, "amplitude": aname, "phase": pname},
        "units": dict(units), "wave_order": list(order),
    })
    return ds


def _parse(lines: list[str], path: Path) -> _IgorText:
    """Walk the lines: ``IGOR`` first, then ``WAVES``/``BEGIN``…``END`` blocks and ``X`` lines."""
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines or not "".join(lines).strip():
        raise DataFormatError("empty file (expected an Igor text file starting with IGOR)", path)
    first = next(i for i, ln in enumerate(lines) if ln.strip())
    if lines[first].strip() != "IGOR":
        raise DataFormatError(f"expected 'IGOR' as the first line, found {lines[first][:40]!r}",
                              path, first + 1)
    out = _IgorText()
    i = first + 1
    while i < len(lines):
        ln = lines[i].strip()
        if not ln:
            i += 1
        elif ln.upper().startswith("WAVES"):
            i = _data_block(lines, i, out, path)
        elif ln.startswith("X"):
            _parse_x_line(ln[1:].strip(), out, path, i + 1)
            i += 1
        else:
            raise DataFormatError(f"unexpected line {ln[:40]!r} (expected WAVES, X or blank)",
                                  path, i + 1)
    if not out.order:
        raise DataFormatError("no WAVES/BEGIN/END data block found", path)
    return out


def _data_block(lines: list[str], i: int, out: _IgorText, path: Path) -> int:
    """Read the ``WAVES`` line at ``i`` and its ``BEGIN``…``END`` block into ``out``; return the
    index of the line after ``END``."""
    n = len(lines)
    ln = lines[i].strip()
    names = [s for s in re.split(r"[\s,]+", re.sub(r"^WAVES(/\S*)?", "", ln, flags=re.I)) if s]
    if not names:
        raise DataFormatError("WAVES line names no columns", path, i + 1)
    dup = {s for s in names if names.count(s) > 1 or s in out.columns}
    if dup:
        raise DataFormatError(f"duplicate wave name(s) {sorted(dup)}", path, i + 1)
    j = i + 1
    while j < n and not lines[j].strip():
        j += 1
    if j >= n or lines[j].strip().upper() != "BEGIN":
        raise DataFormatError("expected BEGIN after the WAVES line", path, j + 1 if j < n else i + 1)
    rows = []
    k = j + 1
    while k < n and lines[k].strip().upper() != "END":
        cells = lines[k].strip().split()
        if not cells:
            k += 1
            continue
        if cells[0].upper() in ("WAVES", "BEGIN", "X") or lines[k].startswith("X "):
            raise DataFormatError("missing END before this line", path, k + 1)
        if len(cells) != len(names):
            raise DataFormatError(
                f"row has {len(cells)} values, the WAVES line names {len(names)} columns",
                path, k + 1)
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise DataFormatError(f"non-numeric cell {bad[:20]!r}", path, k + 1) from None
        k += 1
    if k >= n:
        raise DataFormatError("missing END after the data block", path, n)
    if not rows:
        raise DataFormatError("data block between BEGIN and END is empty", path, j + 1)
    if not out.order:
        out.first_data_line = j + 2
    arr = np.array(rows, float)
    for c, name in enumerate(names):
        out.columns[name] = arr[:, c]
        out.order.append(name)
    return k + 1


def _frequency(parsed: _IgorText, path: Path) -> tuple[str | None, np.ndarray]:
    """(name of the frequency column or None, frequency in file order), checked finite, without
    repeats and monotonic; errors name the line of the offending row."""
    lengths = {len(parsed.columns[c]) for c in parsed.order}
    if len(lengths) != 1:
        raise DataFormatError("data blocks have different lengths", path)
    fname = _pick(parsed.order, _FREQ_RE)
    if fname is not None:
        freq = parsed.columns[fname]
    else:
        xs = parsed.xscale
        scaled = [xs[w] for w in parsed.order if w in xs and xs[w][2].strip().lower() == "hz"]
        if not scaled:
            raise DataFormatError("no frequency column (a wave named *Freq*, or SetScale/P x in Hz)",
                                  path)
        x0, dx, _ = scaled[0]
        freq = x0 + dx * np.arange(lengths.pop())
    line0 = parsed.first_data_line
    if not np.all(np.isfinite(freq)):
        bad = int(np.flatnonzero(~np.isfinite(freq))[0])
        raise DataFormatError("frequency is not finite", path, line0 + bad)
    df = np.diff(freq)
    if np.any(df == 0):
        bad = int(np.flatnonzero(df == 0)[0]) + 1
        raise DataFormatError(f"duplicate frequency {freq[bad]:g} Hz", path, line0 + bad)
    if df.size and not (np.all(df > 0) or np.all(df < 0)):
        bad = int(np.flatnonzero(np.sign(df) != np.sign(df[0]))[0]) + 1
        raise DataFormatError(f"frequencies are not monotonic at {freq[bad]:g} Hz", path,
                              line0 + bad)
    return fname, freq


def _pick(names: Sequence[str], pattern: re.Pattern, exclude: Iterable[str] = ()) -> str | None:
    for n in names:
        if n not in exclude and pattern.search(n):
            return n
    return None


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _parse_x_line(cmd: str, out: _IgorText, path: Path, lineno: int) -> None:
    """Interpret the ``X`` commands we understand (Note, SetScale); warn on broken ones."""
    for part in _split_commands(cmd):
        part = part.strip()
        try:
            if part.startswith("Note"):
                m = re.match(r"Note(?:/\S+)?\s+([^,\s]+)\s*,\s*", part)
                if not m:
                    raise ValueError("cannot parse Note command")
                q = part.find('"', m.end() - 1)
                if q < 0:
                    raise ValueError("Note without a string")
                value, _ = _igor_string(part, q)
                w = m.group(1)
                old = out.notes.get(w)
                out.notes[w] = (old + "\r" + value) if old else value  # Igor's Note adds a CR
            elif part.startswith("SetScale"):
                m = re.match(r'SetScale(/P|/I)?\s+([xyzdt])\s+([^,]+),\s*([^,]+),\s*"([^"]*)"\s*,\s*(\S+)',
                             part)
                if not m:
                    raise ValueError("cannot parse SetScale command")
                mode, dim, a, b, unit, wave = m.groups()
                if dim == "y" or dim == "d":
                    out.units[wave] = unit
                elif dim == "x" and mode == "/P":
                    out.xscale[wave] = (float(a), float(b), unit)
        except ValueError as exc:
            warnings.warn(f"{path.name}, line {lineno}: ignored X command ({exc})", DataWarning,
                          stacklevel=5)


def _split_commands(cmd: str) -> list[str]:
    """Split ``a; b`` on semicolons outside string literals."""
    out, cur, inq, esc = [], [], False, False
    for c in cmd:
        if inq:
            cur.append(c)
            if esc:
                esc = False
            elif c == "\\":
                esc = True
            elif c == '"':
                inq = False
            continue
        if c == '"':
            inq = True
        if c == ";":
            out.append("".join(cur))
            cur = []
            continue
        cur.append(c)
    out.append("".join(cur))
    return out


def _igor_string(text: str, start: int) -> tuple[str, int]:
    """Parse the Igor string literal that starts at ``text[start] == '"'``; return (value, end)."""
    out = []
    i = start + 1
    while i < len(text):
        c = text[i]
        if c == "\\" and i + 1 < len(text):
            out.append(_ESC.get(text[i + 1], text[i + 1]))
            i += 2
            continue
        if c == '"':
            return "".join(out), i + 1
        out.append(c)
        i += 1
    raise ValueError("unterminated string")


# --------------------------------------------------------------------------------------------
# writing


def _igor_escape(s: str) -> str:
    return (s.replace("\\", "\\\\").replace('"', '\\"').replace("\r", "\\r")
            .replace("\n", "\\n").replace("\t", "\\t"))


def write_tune(
    path: str | Path,
    frequency: np.ndarray | xr.Dataset,
    amplitude: np.ndarray | None = None,
    phase: np.ndarray | None = None,
    *,
    note: Mapping | None = None,
    amplitude_units: str = "V",
    line_ending: str = "\r",
    names: tuple[str, str, str] = ("Frequency", "Phase", "Amp"),
    note_chunk: int = 400,
) -> Path:
    """Write an Asylum-style Igor-text tune (columns Frequency, Phase, Amp; CR line endings).

    ``frequency`` may be a Dataset from :func:`read_tune` (its amplitude, phase and note are
    used). Numbers are written with round-trip precision so :func:`read_tune` returns them exactly.
    """
    import xarray as xr

    if isinstance(frequency, xr.Dataset):
        ds = frequency
        amplitude = ds["amplitude"].values if amplitude is None else amplitude
        phase = ds["phase"].values if phase is None and "phase" in ds else phase
        note = ds.attrs.get("note") if note is None else note
        amplitude_units = ds["amplitude"].attrs.get("units", amplitude_units) or amplitude_units
        frequency = ds["frequency"].values
    if line_ending not in ("\r", "\n", "\r\n"):
        raise ParameterError(f"line_ending must be CR, LF or CRLF, got {line_ending!r}")
    f = np.asarray(frequency, float)
    cols = [(names[0], f)]
    if phase is not None:
        cols.append((names[1], np.asarray(phase, float)))
    if amplitude is not None:
        cols.append((names[2], np.asarray(amplitude, float)))
    if any(c.shape != f.shape for _, c in cols):
        raise ParameterError("frequency, phase and amplitude must have the same length")
    out = ["IGOR", "WAVES\t" + "\t".join(n for n, _ in cols), "BEGIN"]
    fmt = format_value
    for row in zip(*(c for _, c in cols)):
        out.append("\t" + "\t".join(fmt(float(v)) for v in row))
    out.append("END")
    out.append(f'X SetScale/P x 0,0.002,"s", {names[0]}; SetScale y 0,0,"Hz", {names[0]}')
    if phase is not None:
        out.append(f'X SetScale/P x 0,0.002,"s", {names[1]}; SetScale y 180,-180,"deg", {names[1]}')
    if amplitude is not None:
        out.append(f'X SetScale/P x 0,0.002,"s", {names[2]}; SetScale y 10,-10,"{amplitude_units}", '
                   f'{names[2]}')
    if note:
        target = names[2] if amplitude is not None else names[0]
        text = format_note(note)
        items = text.split("\r")[:-1]
        chunk: list[str] = []
        size = 0
        for it in items:
            chunk.append(it)
            size += len(it) + 1
            if size >= note_chunk:
                out.append(f'X Note {target}, "{_igor_escape(chr(13).join(chunk) + chr(13))}"')
                chunk, size = [], 0
        if chunk:
            out.append(f'X Note {target}, "{_igor_escape(chr(13).join(chunk) + chr(13))}"')
    path = Path(path)
    path.write_bytes((line_ending.join(out) + line_ending).encode("utf-8"))
    return path
