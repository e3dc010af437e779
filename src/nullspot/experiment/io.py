"""Readers and writers for instrument files: Asylum Igor-text tunes, Igor binary waves, sweep logs.

* :func:`read_tune` / :func:`write_tune` — Igor text (``IGOR`` / ``WAVES`` / ``BEGIN`` … ``END`` /
  ``X`` commands) with CR, LF or CRLF line endings; ``X Note <wave>, "key: value\\r…"`` lines are
  parsed into a dict (numbers as numbers) in ``attrs["note"]``.
* :func:`read_ibw` / :func:`write_ibw` — Igor binary waves (Asylum images with labelled layers).
* :func:`read_log` — the laser-sweep log CSV (row *i* belongs to the tune ``…_000i``).
* :func:`load_tunes` — tune files and folders → tunes with positions, skipping (with a reason) the
  files that cannot be read, so the rest of the sweep can still be analysed.
"""

from __future__ import annotations

import csv
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np
import xarray as xr

from .errors import DataFormatError, DataWarning

__all__ = [
    "LOG_COLUMNS", "SweepFiles", "format_note", "index_from_name", "load_from_name", "load_tunes",
    "parse_note", "position_from_name", "read_ibw", "read_log", "read_tune", "write_ibw",
    "write_log", "write_tune",
]

LOG_COLUMNS = ("position_x_um", "dc_bias_V", "load_nN", "setpoint_V", "invols_m_per_V",
               "resonance_freq_Hz", "q_factor", "image_path", "timestamp")
_LOG_NUMERIC = ("position_x_um", "dc_bias_V", "load_nN", "setpoint_V", "invols_m_per_V",
                "resonance_freq_Hz", "q_factor")

# --------------------------------------------------------------------------------------------
# file names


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


# --------------------------------------------------------------------------------------------
# notes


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


def _format_value(v) -> str:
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
            raise DataFormatError(f"note key {k!r} may not contain ':' or line breaks")
        s = _format_value(v)
        if "\r" in s or "\n" in s:
            raise DataFormatError(f"note value of {k!r} may not contain line breaks")
        parts.append(f"{k}: {s}")
    return "\r".join(parts) + ("\r" if parts else "")


_ESC = {"r": "\r", "n": "\n", "t": "\t", '"': '"', "\\": "\\", "'": "'"}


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


def _igor_escape(s: str) -> str:
    return (s.replace("\\", "\\\\").replace('"', '\\"').replace("\r", "\\r")
            .replace("\n", "\\n").replace("\t", "\\t"))


# --------------------------------------------------------------------------------------------
# Igor text tunes


def _decode(raw: bytes) -> str:
    for enc in ("utf-8", "cp1252"):
        try:
            return raw.decode(enc)
        except UnicodeDecodeError:
            continue
    return raw.decode("latin-1")


def _split_lines(text: str) -> list[str]:
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


_FREQ_RE = re.compile(r"freq", re.IGNORECASE)
_AMP_RE = re.compile(r"^(amp|amplitude|mag|magnitude|r)\d*$|amp", re.IGNORECASE)
_PHASE_RE = re.compile(r"phase|^theta", re.IGNORECASE)


def _pick(names: Sequence[str], pattern: re.Pattern, exclude: Iterable[str] = ()) -> str | None:
    for n in names:
        if n not in exclude and pattern.search(n):
            return n
    return None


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
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DataFormatError(f"cannot read file ({exc.strerror or exc})", path) from None
    lines = _split_lines(_decode(raw))
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines or not "".join(lines).strip():
        raise DataFormatError("empty file (expected an Igor text file starting with IGOR)", path)
    first = next(i for i, ln in enumerate(lines) if ln.strip())
    if lines[first].strip() != "IGOR":
        raise DataFormatError(f"expected 'IGOR' as the first line, found {lines[first][:40]!r}",
                              path, first + 1)
    columns: dict[str, np.ndarray] = {}
    order: list[str] = []
    notes: dict[str, str] = {}
    units: dict[str, str] = {}
    xscale: dict[str, tuple[float, float, str]] = {}
    i = first + 1
    n = len(lines)
    while i < n:
        ln = lines[i].strip()
        if not ln:
            i += 1
            continue
        if ln.upper().startswith("WAVES"):
            names = [s for s in re.split(r"[\s,]+", re.sub(r"^WAVES(/\S*)?", "", ln, flags=re.I))
                     if s]
            if not names:
                raise DataFormatError("WAVES line names no columns", path, i + 1)
            dup = {s for s in names if names.count(s) > 1 or s in columns}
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
            arr = np.array(rows, float)
            for c, name in enumerate(names):
                columns[name] = arr[:, c]
                order.append(name)
            block_first_line = j + 2
            columns.setdefault("__line0__", np.array([block_first_line]))
            i = k + 1
            continue
        if ln.startswith("X"):
            _parse_x_line(ln[1:].strip(), notes, units, xscale, path, i + 1)
            i += 1
            continue
        raise DataFormatError(f"unexpected line {ln[:40]!r} (expected WAVES, X or blank)", path, i + 1)
    line0 = int(columns.pop("__line0__", np.array([1]))[0])
    if not order:
        raise DataFormatError("no WAVES/BEGIN/END data block found", path)
    lengths = {len(columns[c]) for c in order}
    if len(lengths) != 1:
        raise DataFormatError("data blocks have different lengths", path)
    fname = _pick(order, _FREQ_RE)
    if fname is not None:
        freq = columns[fname]
    else:
        scaled = [(w, xscale[w]) for w in order if w in xscale and xscale[w][2].strip().lower() == "hz"]
        if not scaled:
            raise DataFormatError("no frequency column (a wave named *Freq*, or SetScale/P x in Hz)",
                                  path)
        x0, dx, _ = scaled[0][1]
        freq = x0 + dx * np.arange(lengths.pop())
    if not np.all(np.isfinite(freq)):
        bad = int(np.flatnonzero(~np.isfinite(freq))[0])
        raise DataFormatError("frequency is not finite", path, line0 + bad)
    df = np.diff(freq)
    if freq.size > 1:
        if np.any(df == 0):
            bad = int(np.flatnonzero(df == 0)[0]) + 1
            raise DataFormatError(f"duplicate frequency {freq[bad]:g} Hz", path, line0 + bad)
        if not (np.all(df > 0) or np.all(df < 0)):
            sign = np.sign(df[0])
            bad = int(np.flatnonzero(np.sign(df) != sign)[0]) + 1
            raise DataFormatError(f"frequencies are not monotonic at {freq[bad]:g} Hz", path,
                                  line0 + bad)
    flip = freq.size > 1 and df[0] < 0
    sl = slice(None, None, -1) if flip else slice(None)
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
    for w, txt in notes.items():
        parsed_notes[w] = parse_note(txt)
        merged.update(parsed_notes[w])
    ds = xr.Dataset(data, coords={"frequency": ("frequency", freq[sl], {"units": "Hz"})})
    ds.attrs.update({
        "source": str(path), "note": merged, "notes": parsed_notes,
        "columns": {"frequency": fname, "amplitude": aname, "phase": pname},
        "units": dict(units), "wave_order": list(order),
    })
    return ds


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _parse_x_line(cmd: str, notes: dict, units: dict, xscale: dict, path: Path, lineno: int) -> None:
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
                notes[w] = (notes[w] + "\r" + value) if notes.get(w) else value  # Igor's Note adds a CR
            elif part.startswith("SetScale"):
                m = re.match(r'SetScale(/P|/I)?\s+([xyzdt])\s+([^,]+),\s*([^,]+),\s*"([^"]*)"\s*,\s*(\S+)',
                             part)
                if not m:
                    raise ValueError("cannot parse SetScale command")
                mode, dim, a, b, unit, wave = m.groups()
                if dim == "y" or dim == "d":
                    units[wave] = unit
                elif dim == "x" and mode == "/P":
                    xscale[wave] = (float(a), float(b), unit)
        except ValueError as exc:
            warnings.warn(f"{path.name}, line {lineno}: ignored X command ({exc})", DataWarning,
                          stacklevel=4)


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
    if isinstance(frequency, xr.Dataset):
        ds = frequency
        amplitude = ds["amplitude"].values if amplitude is None else amplitude
        phase = ds["phase"].values if phase is None and "phase" in ds else phase
        note = ds.attrs.get("note") if note is None else note
        amplitude_units = ds["amplitude"].attrs.get("units", amplitude_units) or amplitude_units
        frequency = ds["frequency"].values
    if line_ending not in ("\r", "\n", "\r\n"):
        raise DataFormatError("line_ending must be CR, LF or CRLF")
    f = np.asarray(frequency, float)
    cols = [(names[0], f)]
    if phase is not None:
        cols.append((names[1], np.asarray(phase, float)))
    if amplitude is not None:
        cols.append((names[2], np.asarray(amplitude, float)))
    if any(c.shape != f.shape for _, c in cols):
        raise DataFormatError("frequency, phase and amplitude must have the same length")
    out = ["IGOR", "WAVES\t" + "\t".join(n for n, _ in cols), "BEGIN"]
    fmt = _format_value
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


# --------------------------------------------------------------------------------------------
# Igor binary waves (images)


def read_ibw(path: str | Path) -> xr.Dataset:
    """Read an Igor binary wave (e.g. an Asylum PFM image) with ``igor2``.

    Returns a Dataset with one 2-D variable per layer (named by the layer labels, e.g.
    ``AmplitudeTrace``, ``PhaseRetrace``; ``layer<i>`` when unlabelled) on dims ``(y, x)``
    (slow, fast scan), coordinates in metres from the wave scaling, and ``attrs``: ``note`` (dict),
    ``labels``, ``scan_size_m`` (from the note's ``ScanSize``, else from the scaling), ``name``,
    ``source``. Any failure to parse → :class:`DataFormatError` naming the file.
    """
    path = Path(path)
    try:
        from igor2 import binarywave
    except ImportError:  # pragma: no cover - optional dependency
        raise DataFormatError("reading .ibw needs the 'igor2' package (pip install igor2)", path) from None
    try:
        d = binarywave.load(str(path))
        wave = d["wave"]
        data = np.asarray(wave["wData"])
        header = wave["wave_header"]
        note_raw = wave.get("note", b"") or b""
        labels_raw = wave.get("labels") or [[], [], [], []]
        sfA = np.asarray(header.get("sfA", [1, 1, 1, 1]), float)
        sfB = np.asarray(header.get("sfB", [0, 0, 0, 0]), float)
        name = header.get("bname", b"")
    except DataFormatError:
        raise
    except Exception as exc:  # igor2 raises struct.error, ValueError, KeyError, … on bad files
        raise DataFormatError(f"not a readable Igor binary wave ({type(exc).__name__}: {exc})",
                              path) from None
    if data.ndim not in (2, 3) or data.size == 0:
        raise DataFormatError(f"expected a 2-D image or a stack of layers, got shape {data.shape}", path)
    if not np.issubdtype(data.dtype, np.number):
        raise DataFormatError(f"wave data are not numeric ({data.dtype})", path)
    if data.ndim == 2:
        data = data[:, :, None]
    nlay = data.shape[2]
    layer_labels = []
    lab = labels_raw[2] if len(labels_raw) > 2 else []
    for i in range(nlay):
        s = ""
        if len(lab) > i + 1:  # igor2 puts the whole-dimension label first
            s = lab[i + 1].decode("latin-1", "replace") if isinstance(lab[i + 1], bytes) else str(lab[i + 1])
        s = s.strip("\x00").strip()
        layer_labels.append(s if s and s.isidentifier() else (s or f"layer{i}"))
    seen: dict[str, int] = {}
    for i, s in enumerate(layer_labels):
        if s in seen:
            layer_labels[i] = f"{s}_{i}"
        seen[s] = i
    note = parse_note(note_raw.decode("latin-1", "replace") if isinstance(note_raw, bytes) else str(note_raw))
    nx, ny = data.shape[0], data.shape[1]
    x = sfB[0] + sfA[0] * np.arange(nx)
    y = sfB[1] + sfA[1] * np.arange(ny)
    scan = note.get("ScanSize")
    if not isinstance(scan, (int, float)) or not math.isfinite(scan) or scan <= 0:
        scan = float(abs(sfA[0]) * nx)
    ds = xr.Dataset(
        {lbl: (("y", "x"), np.asarray(data[:, :, i], float).T) for i, lbl in enumerate(layer_labels)},
        coords={"x": ("x", x, {"units": "m", "long_name": "fast scan"}),
                "y": ("y", y, {"units": "m", "long_name": "slow scan"})},
    )
    ds.attrs.update({"note": note, "labels": layer_labels, "scan_size_m": float(scan),
                     "name": name.decode("latin-1", "replace") if isinstance(name, bytes) else str(name),
                     "source": str(path)})
    return ds


def write_ibw(
    path: str | Path,
    layers: Mapping[str, np.ndarray],
    *,
    scan_size_m: float,
    note: Mapping | None = None,
    name: str | None = None,
) -> Path:
    """Write labelled image layers (each ``(ny, nx)``, rows = slow scan) as an Asylum-style .ibw.

    Needs ``igorwriter``; the layout matches what :func:`read_ibw` reads (and Asylum writes):
    data ``(nx, ny, layers)``, x/y scaling in metres, layer labels, ``ScanSize`` in the note.
    """
    try:
        from igorwriter import IgorWave
    except ImportError:  # pragma: no cover - optional dependency
        raise DataFormatError("writing .ibw needs the 'igorwriter' package (pip install igorwriter)") from None
    arrays = [np.asarray(a, np.float32) for a in layers.values()]
    if not arrays or any(a.shape != arrays[0].shape or a.ndim != 2 for a in arrays):
        raise DataFormatError("layers must be 2-D arrays of one shape")
    ny, nx = arrays[0].shape
    stack = np.stack([a.T for a in arrays], axis=2)
    path = Path(path)
    w = IgorWave(stack, name=name or re.sub(r"\W", "_", path.stem)[:31] or "wave0")
    w.set_dimscale("x", 0.0, scan_size_m / nx, "m")
    w.set_dimscale("y", 0.0, scan_size_m / nx, "m")
    for i, lbl in enumerate(layers):
        w.set_dimlabel(2, i, str(lbl))
    full = {"ScanSize": float(scan_size_m), "ScanPoints": nx, "ScanLines": ny}
    full.update(note or {})
    w.set_note(format_note(full))
    w.save(str(path))
    return path


# --------------------------------------------------------------------------------------------
# sweep log


def read_log(path: str | Path):
    """Read a laser-sweep log CSV into a ``pandas.DataFrame`` indexed by row (= sweep index).

    Numeric columns (``position_x_um``, ``load_nN``, ``invols_m_per_V``, …) are parsed as floats;
    a non-numeric cell or a ragged row raises :class:`DataFormatError` naming file and line. The
    ``resonance_freq_Hz``/``q_factor`` columns are kept but never used by the analysis (in the
    published sample they hold the tune window start, not the resonance).
    """
    import pandas as pd

    path = Path(path)
    try:
        text = _decode(path.read_bytes())
    except OSError as exc:
        raise DataFormatError(f"cannot read log ({exc.strerror or exc})", path) from None
    rows = list(csv.reader(_split_lines(text)))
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
    """Write a sweep log CSV with the standard columns (missing ones left empty)."""
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(LOG_COLUMNS)
        for r in rows:
            w.writerow([_format_value(r[c]) if c in r and not isinstance(r[c], str) else r.get(c, "")
                        for c in LOG_COLUMNS])
    return path


# --------------------------------------------------------------------------------------------
# collections of files


@dataclass
class SweepFiles:
    """Tunes of one sweep, their positions (µm) and what was skipped and why."""

    tunes: list[xr.Dataset]
    positions_um: np.ndarray
    paths: list[Path]
    position_source: str
    invols_m_per_v: np.ndarray  # NaN where unknown
    loads_nn: np.ndarray  # NaN where unknown
    skipped: list[dict] = field(default_factory=list)


def _expand(paths: Sequence[str | Path], patterns: Sequence[str]) -> list[Path]:
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = sorted({q for pat in patterns for q in p.glob(pat) if q.is_file()})
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise DataFormatError("no such file or folder", p)
    return out


def find_log(folder: str | Path) -> Path | None:
    """The sweep log in ``folder`` (a ``*log*.csv``), or None."""
    logs = sorted(Path(folder).glob("*[Ll]og*.csv"))
    return logs[0] if logs else None


def load_tunes(
    paths: Sequence[str | Path],
    *,
    log: str | Path | None = None,
    positions_um: Sequence[float] | None = None,
    strict: bool = False,
) -> SweepFiles:
    """Read tune files (or every ``Tune*.txt``/``*.txt`` in given folders) with their positions.

    Positions: ``positions_um`` (explicit, in file order) > the log's ``position_x_um`` (row =
    trailing index of the file name) > the file name's ``_X<nm>_``. A file that cannot be read, or
    that has no position, is skipped with a :class:`DataWarning` and listed in ``skipped`` (with
    ``strict=True`` the error is raised instead). If no log is given and a folder holds one, it is
    used. The result is sorted by position; two files at one position → error.
    """
    files = _expand(paths, ("Tune*.txt", "tune*.txt"))
    if not files:
        files = _expand(paths, ("*.txt",))
    if not files:
        raise DataFormatError(f"no tune files found in {', '.join(str(p) for p in paths)}")
    if positions_um is not None and len(positions_um) != len(files):
        raise DataFormatError(f"{len(positions_um)} explicit positions for {len(files)} tune files")
    if log is None and positions_um is None:
        for p in paths:
            if Path(p).is_dir() and find_log(p) is not None:
                log = find_log(p)
                break
    logdf = read_log(log) if log is not None else None
    if logdf is not None and "position_x_um" not in logdf.columns and positions_um is None:
        raise DataFormatError("log has no position_x_um column", log, 1)
    skipped: list[dict] = []
    tunes, pos, used, inv, loads = [], [], [], [], []
    source = "explicit" if positions_um is not None else ("log" if logdf is not None else "file name")

    def skip(p: Path, why: str) -> None:
        if strict:
            raise DataFormatError(why, p)
        warnings.warn(f"skipped {p.name}: {why}", DataWarning, stacklevel=3)
        skipped.append({"file": str(p), "reason": why})

    for k, p in enumerate(files):
        inv_k, load_k = math.nan, load_from_name(p.name) or math.nan
        if positions_um is not None:
            x = float(positions_um[k])
        elif logdf is not None:
            idx = index_from_name(p.name)
            if idx is None:
                skip(p, "no trailing _<index> in the file name to match a log row")
                continue
            if idx >= len(logdf):
                skip(p, f"index {idx} has no row in the log ({len(logdf)} rows) "
                        f"{Path(log).name}")
                continue
            row = logdf.iloc[idx]
            x = float(row["position_x_um"])
            if not math.isfinite(x):
                skip(p, f"log row {idx} (line {int(row['_line'])}) has no position")
                continue
            xn = position_from_name(p.name)
            if xn is not None and abs(xn - x) > 1e-3:
                warnings.warn(f"{p.name}: file name says X = {xn:g} µm, log row {idx} says "
                              f"{x:g} µm; using the log", DataWarning, stacklevel=2)
            inv_k = float(row["invols_m_per_V"]) if "invols_m_per_V" in row else math.nan
            if "load_nN" in row and math.isfinite(float(row["load_nN"])):
                load_k = float(row["load_nN"])
        else:
            xn = position_from_name(p.name)
            if xn is None:
                skip(p, "no position: no _X<nm>_ in the file name and no log or explicit positions")
                continue
            x = xn
        try:
            ds = read_tune(p)
        except DataFormatError as exc:
            if strict:
                raise
            skip(p, str(exc))
            continue
        if "amplitude" not in ds:
            skip(p, "no amplitude column")
            continue
        if not math.isfinite(inv_k):
            v = ds.attrs["note"].get("InvOLS")
            inv_k = float(v) if isinstance(v, (int, float)) else math.nan
        tunes.append(ds)
        pos.append(x)
        used.append(p)
        inv.append(inv_k)
        loads.append(load_k)
    if not tunes:
        raise DataFormatError("no readable tune file among the inputs: "
                              + "; ".join(f"{Path(s['file']).name}: {s['reason']}" for s in skipped))
    order = np.argsort(pos, kind="stable")
    pos_arr = np.asarray(pos, float)[order]
    if np.any(np.diff(pos_arr) == 0):
        d = pos_arr[np.flatnonzero(np.diff(pos_arr) == 0)[0]]
        names = [used[i].name for i in order if pos[i] == d]
        raise DataFormatError(f"two tunes at position {d:g} µm: {', '.join(names)}")
    return SweepFiles(
        tunes=[tunes[i] for i in order], positions_um=pos_arr, paths=[used[i] for i in order],
        position_source=source, invols_m_per_v=np.asarray(inv, float)[order],
        loads_nn=np.asarray(loads, float)[order], skipped=skipped,
    )
