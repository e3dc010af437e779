"""Collections of instrument files: the tunes of a sweep, the images of a contrast series.

One helper, :func:`collect_files`, serves both. Inputs are files or folders (a folder gives the
files matching the kind's patterns). Each file's position (µm) comes from, in this order:
explicit ``positions_um`` (in file order) > the sweep log's ``position_x_um`` (the row named by
the file's trailing ``_<index>``, or for images by the log's ``image_path``) > the ``_X<nm>_``
field of the file name. A file without a position, or that cannot be read, is skipped with a
:class:`DataWarning` and listed in ``skipped`` with the reason (``strict=True``: raised), so the
rest of a sweep can still be analysed. The result is sorted by position; two files at one
position are an error naming both.

Where a file's name carries ``_X<nm>_`` and a log row is matched to it, the two positions are
cross-checked: any disagreement (a deleted or shuffled log row, negated or nm-scaled positions,
a file without a log row) is a :class:`DataFormatError` naming the file and the log row, unless
the caller says which source wins (``positions_from="names"`` or ``"log"``; the other source's
disagreements are then reported as a :class:`DataWarning`). With ``"names"`` a log row is used
for the file's other columns (InvOLS, load) only where its position agrees.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from ..errors import DataFormatError, DataWarning
from .ibw import find_layers, read_ibw
from .igor_text import read_tune
from .names import index_from_name, load_from_name, position_from_name
from .sweep_log import find_log, read_log

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["POSITION_SOURCES", "FileCollection", "SweepFiles", "collect_files", "load_images",
           "load_tunes"]

#: Values of ``positions_from`` (which source wins when file names and log disagree).
POSITION_SOURCES = ("names", "log")
_AGREE_UM = 1e-3  # names carry whole nm: positions agree within 1 nm


@dataclass
class FileCollection:
    """Readable files of one kind, sorted by position (µm), and what was skipped and why."""

    datasets: list
    positions_um: np.ndarray
    paths: list[Path]
    log_rows: list  # the log row (pandas Series) of each file, None where positions came otherwise
    position_source: str  # "explicit", "log" or "file name"
    skipped: list[dict] = field(default_factory=list)
    log: object = None  # the sweep log as read (pandas DataFrame), None where none was used


def _expand(paths: Sequence[str | Path], patterns: Sequence[str]) -> list[Path]:
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out.extend(sorted({q for pat in patterns for q in p.glob(pat) if q.is_file()}))
        elif p.exists():
            out.append(p)
        else:
            raise DataFormatError("no such file or folder", p)
    return out


def collect_files(
    paths: Sequence[str | Path],
    *,
    kind: str,
    patterns: Sequence[Sequence[str]],
    read: Callable[[Path], object],
    log: str | Path | None = None,
    positions_um: Sequence[float] | None = None,
    strict: bool = False,
    discover_log: bool = False,
    log_name_column: str | None = None,
    positions_from: str | None = None,
) -> FileCollection:
    """Read the files of one ``kind`` (``"tune"``, ``"image"``) with their positions.

    ``patterns``: groups of glob patterns for folders, tried in order until one finds files.
    ``read(path)`` returns the file's data or raises :class:`DataFormatError` (the file is then
    skipped). ``discover_log``: use a ``*log*.csv`` of a given folder when no log is given.
    ``log``: the sweep log's path, or the log already read (:func:`read_log`'s DataFrame, so a
    caller reading several kinds of file from one folder parses it once). ``log_name_column``: a log column holding file paths matched (by base name, any case)
    before the trailing index. ``positions_from``: None (file names and log must agree), ``"names"``
    or ``"log"`` (that source wins; module doc).
    """
    if positions_from is not None and positions_from not in POSITION_SOURCES:
        from ...errors import ParameterError

        raise ParameterError(f"positions_from must be one of {', '.join(POSITION_SOURCES)}, "
                             f"got {positions_from!r}")
    files: list[Path] = []
    for group in patterns or [()]:
        files = _expand(paths, group)
        if files:
            break
    if not files:
        globs = " or ".join(", ".join(g) for g in patterns if g)
        raise DataFormatError(f"no {kind} files{f' ({globs})' if globs else ''} found in "
                              f"{', '.join(str(p) for p in paths)}")
    if positions_um is not None and len(positions_um) != len(files):
        raise DataFormatError(f"{len(positions_um)} explicit positions for {len(files)} {kind} files")
    if discover_log and log is None and positions_um is None:
        log = next((find_log(p) for p in paths if Path(p).is_dir() and find_log(p) is not None), None)
    logdf = log if hasattr(log, "columns") else read_log(log) if log is not None else None  # a path or a read log
    if logdf is not None:
        log = Path(logdf.attrs.get("source", "log"))
    if logdf is not None and "position_x_um" not in logdf.columns and positions_um is None:
        if positions_from != "names" or any(position_from_name(p.name) is None for p in files):
            raise DataFormatError("log has no position_x_um column"
                                  + ("" if positions_from == "names" else
                                     "; give --positions, or --positions-from names when the file "
                                     "names carry _X<nm>_"), log, 1)
    by_name: dict[str, int] = {}
    if logdf is not None and log_name_column in logdf.columns:
        for i, name in enumerate(logdf[log_name_column]):
            by_name.setdefault(re.split(r"[\\/]", str(name))[-1].lower(), i)
    if positions_um is not None:
        source = "explicit"
    elif logdf is None:
        source = "file name"
    else:
        source = "file name" if positions_from == "names" else "log"
    skipped: list[dict] = []
    found: list[tuple[float, Path, object, object]] = []
    disagree: list[str] = []
    for k, p in enumerate(files):
        row = None
        xn = position_from_name(p.name)
        if positions_um is not None:
            x, why = float(positions_um[k]), None
        elif logdf is not None and "position_x_um" not in logdf.columns:  # positions_from="names"
            idx = by_name.get(p.name.lower(), index_from_name(p.name))
            x, why = xn, None
            row = logdf.iloc[idx] if idx is not None and idx < len(logdf) else None
        elif logdf is not None:
            x, row, why = _log_position(p, logdf, log, by_name)
            if xn is not None:
                differs = why is None and abs(xn - x) > _AGREE_UM
                if differs:
                    disagree.append(f"{p.name} says X = {xn:g} µm, {Path(log).name} row {row.name} "
                                    f"(line {int(row['_line'])}) says {x:g} µm{_hint(xn, x)}")
                elif why is not None and why.startswith("index") and positions_from != "log":
                    disagree.append(f"{p.name} (X = {xn:g} µm): {why}")
                if positions_from == "names":
                    x, why, row = xn, None, (None if differs else row)
            elif positions_from == "names":
                x, why = None, "no _X<nm>_ in the file name (positions from the file names were asked for)"
        else:
            x = xn
            why = None if x is not None else \
                "no position: no _X<nm>_ in the file name and no log or explicit positions"
        if why is None:
            try:
                data = read(p)
            except DataFormatError as exc:
                if strict:
                    raise (exc if exc.path is not None else DataFormatError(str(exc), p)) from None
                why = str(exc).removeprefix(f"{p.name}: ")
        if why is not None:
            if strict:
                raise DataFormatError(why, p)
            warnings.warn(f"skipped {p.name}: {why}", DataWarning, stacklevel=3)
            skipped.append({"file": str(p), "reason": why})
            continue
        found.append((x, p, data, row))
    if disagree:
        more = f" (and {len(disagree) - 1} more)" if len(disagree) > 1 else ""
        if positions_from is None:
            raise DataFormatError(f"file names and log disagree on positions: {disagree[0]}{more}; "
                                  "choose the source with --positions-from names|log")
        winner, loser = ("file names", "log") if positions_from == "names" else ("log", "file names")
        warnings.warn(f"positions from the {winner} (--positions-from {positions_from}); the {loser} "
                      f"disagree: {disagree[0]}{more}", DataWarning, stacklevel=3)
    if not found:
        raise DataFormatError(f"no readable {kind} file among the inputs: "
                              + "; ".join(f"{Path(s['file']).name}: {s['reason']}" for s in skipped))
    found = [found[i] for i in np.argsort([item[0] for item in found], kind="stable")]
    pos = np.array([item[0] for item in found], float)
    same = np.flatnonzero(np.diff(pos) == 0)
    if same.size:
        d = pos[same[0]]
        names = [item[1].name for item in found if item[0] == d]
        raise DataFormatError(f"two {kind}s at position {d:g} µm: {', '.join(names)}")
    return FileCollection([item[2] for item in found], pos, [item[1] for item in found],
                          [item[3] for item in found], source, skipped, logdf)


def _log_position(p: Path, logdf, log, by_name: dict[str, int]):
    """(position, log row, None) for the file ``p``, or (None, None, reason to skip it)."""
    idx = by_name.get(p.name.lower())
    if idx is None:
        idx = index_from_name(p.name)
    if idx is None:
        return None, None, "no trailing _<index> in the file name to match a log row"
    if idx >= len(logdf):
        return None, None, f"index {idx} has no row in the log ({len(logdf)} rows) {Path(log).name}"
    row = logdf.iloc[idx]
    x = float(row["position_x_um"])
    if not math.isfinite(x):
        return None, None, f"log row {idx} (line {int(row['_line'])}) has no position"
    return x, row, None


def _hint(name_um: float, log_um: float) -> str:
    """A guess at how a log position went wrong (nm instead of µm, sign), or ''."""
    if name_um != 0 and abs(log_um - 1e3 * name_um) <= 1e3 * _AGREE_UM:
        return " (the log looks like nm)"
    if name_um != 0 and abs(log_um + name_um) <= _AGREE_UM:
        return " (negated)"
    return ""


# --------------------------------------------------------------------------------------------
# tunes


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
    log: object = None  # the sweep log as read (pandas DataFrame), None where none was used


def _read_tune_with_amplitude(p: Path):
    ds = read_tune(p)
    if "amplitude" not in ds:
        raise DataFormatError("no amplitude column")
    return ds


def load_tunes(
    paths: Sequence[str | Path],
    *,
    log: str | Path | None = None,
    positions_um: Sequence[float] | None = None,
    strict: bool = False,
    positions_from: str | None = None,
) -> SweepFiles:
    """Read tune files (or every ``Tune*.txt``, else ``*.txt``, in given folders) with their
    positions (module doc; a folder's log is used when none is given).

    Per tune also the InvOLS (log ``invols_m_per_V``, else the note's ``InvOLS``) and the load
    (log ``load_nN``, else ``_L<load>nN`` in the file name), NaN where unknown. A tune without
    a phase column among tunes with one is skipped (its resonant phase is unknown).
    ``positions_from``: which source wins when file names and log disagree (module doc).
    """
    fc = collect_files(paths, kind="tune", patterns=[("Tune*.txt", "tune*.txt"), ("*.txt",)],
                       read=_read_tune_with_amplitude, log=log, positions_um=positions_um,
                       strict=strict, discover_log=True, positions_from=positions_from)
    with_phase = ["phase" in ds for ds in fc.datasets]
    if any(with_phase) and not all(with_phase):  # its resonant phase is unknown: cannot join
        keep = [k for k, ok in enumerate(with_phase) if ok]
        for k in (k for k, ok in enumerate(with_phase) if not ok):
            why = f"no phase column ({sum(with_phase)} of {len(with_phase)} tunes have one)"
            if strict:
                raise DataFormatError(why, fc.paths[k])
            warnings.warn(f"skipped {fc.paths[k].name}: {why}", DataWarning, stacklevel=2)
            fc.skipped.append({"file": str(fc.paths[k]), "reason": why})
        fc.datasets = [fc.datasets[k] for k in keep]
        fc.paths = [fc.paths[k] for k in keep]
        fc.log_rows = [fc.log_rows[k] for k in keep]
        fc.positions_um = fc.positions_um[keep]
    inv, loads = [], []
    for p, ds, row in zip(fc.paths, fc.datasets, fc.log_rows):
        inv_k, load_k = math.nan, load_from_name(p.name) or math.nan
        if row is not None:
            inv_k = float(row["invols_m_per_V"]) if "invols_m_per_V" in row else math.nan
            if "load_nN" in row and math.isfinite(float(row["load_nN"])):
                load_k = float(row["load_nN"])
        if not math.isfinite(inv_k):
            v = ds.attrs["note"].get("InvOLS")
            inv_k = float(v) if isinstance(v, (int, float)) else math.nan
        inv.append(inv_k)
        loads.append(load_k)
    return SweepFiles(tunes=fc.datasets, positions_um=fc.positions_um, paths=fc.paths,
                      position_source=fc.position_source, invols_m_per_v=np.asarray(inv, float),
                      loads_nn=np.asarray(loads, float), skipped=fc.skipped, log=fc.log)


# --------------------------------------------------------------------------------------------
# images


def _read_image_with_layers(p: Path):
    ds = read_ibw(p)
    find_layers(ds)
    return ds


def load_images(
    paths: Sequence[str | Path], *, positions_um: Sequence[float] | None = None,
    log: str | Path | None = None, strict: bool = False, positions_from: str | None = None,
) -> tuple[list[xr.Dataset], np.ndarray, list[dict]]:
    """Read .ibw PFM images (files or folders) with positions (module doc; the log's
    ``image_path`` names the row before the trailing index does). An image without
    amplitude/phase trace or retrace layers is skipped. Returns (images, positions, skipped)."""
    fc = collect_files(paths, kind="image", patterns=[("*.ibw",)], read=_read_image_with_layers,
                       log=log, positions_um=positions_um, strict=strict,
                       log_name_column="image_path", positions_from=positions_from)
    return fc.datasets, fc.positions_um, fc.skipped
