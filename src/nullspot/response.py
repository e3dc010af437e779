"""Labelled results: the forced response on a (frequency, x) grid as an ``xarray.Dataset``."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from .contact import Contact
from .drive import CHANNELS, CHANNEL_UNITS, Drive
from .errors import ParameterError
from .probe import Probe
from .solver import BeamModel

if TYPE_CHECKING:
    import xarray as xr

_NAMES = {0: ("z", "m", "displacement z"), 1: ("dz_dx", "1", "slope z′"),
          2: ("d2z_dx2", "1/m", "curvature z″"), 3: ("d3z_dx3", "1/m^2", "z‴")}


def solve(
    probe: Probe,
    contact: Contact,
    drive: Drive,
    frequencies: np.ndarray | float,
    x: np.ndarray | None = None,
    model: str = "m3",
    *,
    orders: tuple[int, ...] = (0, 1, 2, 3),
    by_channel: bool = False,
    points: int = 600,
) -> xr.Dataset:
    """Forced response z, z′, z″, z‴ (complex, SI) on dims (frequency, x).

    ``frequencies`` in Hz (> 0); ``x`` positions along the lever in metres (default ``points``+1
    evenly spaced over [0, L]). With ``by_channel=True`` a ``channel`` dimension holds each
    excitation channel of ``drive`` solved alone (they sum to the combined response).
    """
    import xarray as xr

    f = np.atleast_1d(np.asarray(frequencies, float))
    if f.ndim != 1:
        raise ParameterError("frequencies must be a 1-D array of Hz")
    if x is None:
        x = np.linspace(0.0, probe.length, int(points) + 1)
    x = np.atleast_1d(np.asarray(x, float))
    if x.ndim != 1 or x.size == 0:
        raise ParameterError("x must be a non-empty 1-D array of positions in metres")
    if not np.all(np.isfinite(x)) or np.any(x < 0) or np.any(x > probe.length * (1 + 1e-12)):
        raise ParameterError(f"positions x must lie on the lever, 0 ≤ x ≤ L = {probe.length:g} m")
    bad = [o for o in orders if o not in _NAMES]
    if bad or not orders:
        raise ParameterError("orders must be a non-empty subset of (0, 1, 2, 3)")
    if drive.is_zero:
        raise ParameterError("the drive is zero in every channel; set at least one amplitude")
    bm = BeamModel(probe, contact, model, drive.overhang_width_ratio)
    omega = 2 * np.pi * f
    bm.check_frequencies(omega)
    amps_all = np.array(drive.amplitudes(), float)
    if by_channel:
        used = [i for i, a in enumerate(amps_all) if a != 0]
        amps = np.zeros((len(used), len(CHANNELS)))
        for row, i in enumerate(used):
            amps[row, i] = amps_all[i]
        channels = [CHANNELS[i] for i in used]
    else:
        amps = amps_all[None, :]
    res = bm.fields(omega, np.minimum(x / probe.length, 1.0), amps, orders)
    coords = {"frequency": ("frequency", f, {"units": "Hz"}),
              "x": ("x", x, {"units": "m", "long_name": "position along the lever from the clamp"}),
              "x_over_l": ("x", x / probe.length, {"units": "1"})}
    data = {}
    for j in orders:
        name, unit, long = _NAMES[j]
        arr = res[j]  # (F, n_out, X)
        if by_channel:
            data[name] = (("frequency", "channel", "x"), arr, {"units": unit, "long_name": long})
        else:
            data[name] = (("frequency", "x"), arr[:, 0, :], {"units": unit, "long_name": long})
    if by_channel:
        coords["channel"] = ("channel", channels,
                             {"units_per_channel": ", ".join(f"{c}: {CHANNEL_UNITS[c]}" for c in channels)})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(provenance_attrs(probe, contact, drive, bm))
    return ds


def provenance_attrs(probe: Probe, contact: Contact | None, drive: Drive | None, bm: BeamModel | None) -> dict:
    """Every input parameter as flat netCDF-safe attributes (``model``/``tip_model`` when ``bm`` is given)."""
    attrs: dict = {} if bm is None else {"model": bm.model, "tip_model": bm.tip_model}
    attrs.update({"contact_position_m": probe.contact_position, "lever_mass_kg": probe.lever_mass,
                  "nullspot_version": _version()})
    for prefix, obj in (("probe", probe), ("contact", contact), ("drive", drive)):
        if obj is None:
            continue
        for fld in dataclasses.fields(obj):
            v = getattr(obj, fld.name)
            if v is None:
                continue
            if isinstance(v, float) and math.isinf(v):
                v = "inf"
            attrs[f"{prefix}_{fld.name}"] = v
    return attrs


def _version() -> str:
    from ._version import __version__

    return __version__
