"""Tunes over detection positions → a (position × frequency) spectrogram Dataset."""

from __future__ import annotations

import math
import warnings
from typing import Sequence

import numpy as np
import xarray as xr

from .errors import AnalysisError, DataWarning
from .io import SweepFiles, load_tunes

__all__ = ["spectrogram", "spectrogram_from_files"]


def spectrogram(
    tunes: Sequence[xr.Dataset],
    positions_um: Sequence[float],
    *,
    invols_m_per_v: float | Sequence[float] | None = None,
    to_metres: bool = False,
    rtol_grid: float = 1e-6,
) -> xr.Dataset:
    """Stack tunes into a Dataset on dims ``(position, frequency)``.

    Variables: ``amplitude`` (as stored, or in metres when ``to_metres`` — multiplied by
    ``invols_m_per_v``, a scalar or one value per position, e.g. the log's InvOLS), ``phase`` (deg,
    unwrapped along frequency; zero where the file has no phase), ``response`` (complex
    amplitude·e^{i·phase}). Coordinate ``position`` in µm, in the coordinate the positions were
    given in. Tunes on different frequency grids are interpolated onto the first one's grid
    (restricted to the common range), with a :class:`DataWarning`. Attributes: ``sources`` (each
    position's tune file) and ``note_invols_m_per_v`` (the InvOLS in each tune's note, m/V, NaN
    where the note has none), in the order of the positions.
    """
    if len(tunes) == 0:
        raise AnalysisError("no tunes to stack")
    pos = np.asarray(positions_um, float)
    if pos.shape != (len(tunes),):
        raise AnalysisError(f"{pos.size} positions for {len(tunes)} tunes")
    order = np.argsort(pos, kind="stable")
    pos = pos[order]
    tunes = [tunes[i] for i in order]
    f = np.asarray(tunes[0]["frequency"].values, float)
    same = all(t.sizes["frequency"] == f.size and
               np.allclose(t["frequency"].values, f, rtol=rtol_grid, atol=0) for t in tunes)
    if not same:
        lo = max(float(t["frequency"].values[0]) for t in tunes)
        hi = min(float(t["frequency"].values[-1]) for t in tunes)
        f = f[(f >= lo) & (f <= hi)]
        if f.size < 10:
            raise AnalysisError("the tunes' frequency windows overlap in fewer than 10 points")
        warnings.warn("tunes have different frequency grids; interpolated onto a common grid "
                      f"{lo:.6g}–{hi:.6g} Hz", DataWarning, stacklevel=2)
    amp = np.empty((pos.size, f.size))
    ph = np.zeros((pos.size, f.size))
    for k, t in enumerate(tunes):
        ft = t["frequency"].values
        a = t["amplitude"].values.astype(float)
        p = np.unwrap(t["phase"].values.astype(float), period=360.0) if "phase" in t else np.zeros_like(a)
        if same:
            amp[k], ph[k] = a, p
        else:
            amp[k], ph[k] = np.interp(f, ft, a), np.interp(f, ft, p)
    a_units = tunes[0]["amplitude"].attrs.get("units", "") or "a.u."
    if to_metres:
        if invols_m_per_v is None:
            raise AnalysisError("metres requested but no InvOLS given (log, note or factor)")
        inv = np.broadcast_to(np.asarray(invols_m_per_v, float), pos.shape)
        if np.ndim(invols_m_per_v) == 1:
            inv = np.asarray(invols_m_per_v, float)[order]
        if not np.all(np.isfinite(inv)) or np.any(inv <= 0):
            raise AnalysisError("InvOLS must be a positive number at every position")
        amp = amp * inv[:, None]
        a_units = "m"
    resp = amp * np.exp(1j * np.deg2rad(ph))
    ds = xr.Dataset(
        {"amplitude": (("position", "frequency"), amp, {"units": a_units}),
         "phase": (("position", "frequency"), ph, {"units": "deg", "note": "unwrapped along frequency"}),
         "response": (("position", "frequency"), resp, {"units": a_units})},
        coords={"position": ("position", pos, {"units": "um", "long_name": "detection position"}),
                "frequency": ("frequency", f, {"units": "Hz"})},
    )
    ds.attrs["sources"] = [str(t.attrs.get("source", "")) for t in tunes]
    ds.attrs["note_invols_m_per_v"] = [_note_invols(t) for t in tunes]
    return ds


def _note_invols(tune: xr.Dataset) -> float:
    v = tune.attrs.get("note", {}).get("InvOLS")
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def spectrogram_from_files(
    paths: Sequence[str],
    *,
    log: str | None = None,
    positions_um: Sequence[float] | None = None,
    to_metres: bool = False,
    invols_m_per_v: float | None = None,
    positions_from: str | None = None,
) -> tuple[xr.Dataset, SweepFiles]:
    """:func:`nullspot.experiment.io.load_tunes` then :func:`spectrogram` (InvOLS: factor > log/note)."""
    sf = load_tunes(paths, log=log, positions_um=positions_um, positions_from=positions_from)
    inv = invols_m_per_v if invols_m_per_v is not None else sf.invols_m_per_v
    if to_metres and invols_m_per_v is None and not np.all(np.isfinite(sf.invols_m_per_v)):
        raise AnalysisError("metres requested but the log/notes lack InvOLS at some positions; "
                            "give a factor")
    ds = spectrogram(sf.tunes, sf.positions_um, invols_m_per_v=inv, to_metres=to_metres)
    loads = sf.loads_nn[np.isfinite(sf.loads_nn)]
    ds.attrs["load_nN"] = float(np.median(loads)) if loads.size else math.nan
    ds.attrs["position_source"] = sf.position_source
    return ds, sf
