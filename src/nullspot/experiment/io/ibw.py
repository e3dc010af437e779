"""Asylum PFM images as Igor binary waves (.ibw): read (``igor2``), write (``igorwriter``), and
which layer is which (amplitude/phase of trace and retrace, from the layer labels)."""

from __future__ import annotations

import logging
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np

from ...errors import ParameterError
from ..errors import DataFormatError
from .note import format_note, parse_note

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["SCANS", "find_layers", "read_ibw", "write_ibw"]

SCANS = ("trace", "retrace")


def read_ibw(path: str | Path) -> xr.Dataset:
    """Read an Igor binary wave (e.g. an Asylum PFM image) with ``igor2``.

    Returns a Dataset with one 2-D variable per layer (named by the layer labels, e.g.
    ``AmplitudeTrace``, ``PhaseRetrace``; ``layer<i>`` when unlabelled) on dims ``(y, x)``
    (slow, fast scan), coordinates in metres from the wave scaling, and ``attrs``: ``note`` (dict),
    ``labels``, ``scan_size_m`` (from the note's ``ScanSize``, else from the scaling), ``name``,
    ``source``. Any failure to parse → :class:`DataFormatError` naming the file.
    """
    import xarray as xr

    path = Path(path)
    try:
        from igor2 import binarywave
    except ImportError:  # pragma: no cover - optional dependency
        raise DataFormatError("reading .ibw needs the 'igor2' package (pip install igor2)", path) from None
    # igor2 logs whole data blocks of a damaged file: the error below says what matters
    loggers = [logging.getLogger(n) for n in ("igor2", "igor2.binarywave")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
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
        raise DataFormatError(f"not a readable Igor binary wave ({type(exc).__name__}: "
                              f"{str(exc)[:120]})", path) from None
    finally:
        for lg, lv in zip(loggers, levels):
            lg.setLevel(lv)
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
        raise ParameterError("layers must be 2-D arrays of one shape")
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


def find_layers(ds: xr.Dataset) -> dict[str, dict[str, str]]:
    """Map ``{"trace": {"amplitude": name, "phase": name}, "retrace": {...}}`` from layer labels.

    A scan direction is listed only when it has both an amplitude and a phase layer; none at
    all → :class:`DataFormatError` naming the image.
    """
    out: dict[str, dict[str, str]] = {"trace": {}, "retrace": {}}
    for name in ds.data_vars:
        low = str(name).lower()
        kind = "amplitude" if low.startswith(("amp", "mag")) else "phase" if low.startswith("phase") else None
        if kind is None:
            continue
        scan = "retrace" if "retrace" in low else "trace" if "trace" in low else None
        if scan and kind not in out[scan]:
            out[scan][kind] = str(name)
    for scan in SCANS:
        if set(out[scan]) != {"amplitude", "phase"}:
            out.pop(scan)
    if not out:
        raise DataFormatError("no Amplitude/Phase Trace or Retrace layers found (labels: "
                              + ", ".join(map(str, ds.data_vars)) + ")", ds.attrs.get("source"))
    return out
