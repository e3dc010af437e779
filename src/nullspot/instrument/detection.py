"""What a detector sees: the response averaged over a Gaussian laser spot, as displacement
(interferometer) or as slope converted to an apparent displacement (optical beam deflection)."""

from __future__ import annotations

import numpy as np

from ..contact import Contact
from ..drive import Drive
from ..probe import Probe
from ..solver import BeamModel
from ..spot import spot_offsets, spot_weights
from ..studies.sensitivity import obd_calibration

DETECTIONS = ("displacement", "slope")


def detect(probe: Probe, contact: Contact, model: str, detection: str, spot_diameter_um: float,
           frequencies: np.ndarray, x_centres: np.ndarray, drives: dict[str, Drive]) -> dict[str, np.ndarray]:
    """Detected apparent displacement (m) per drive, shape (frequency, centre).

    The spot is a Gaussian of 1/e² diameter ``spot_diameter_um`` (σ = d/4), truncated to the
    lever (light falling beyond the free end is not reflected) and renormalised.
    """
    f = np.atleast_1d(np.asarray(frequencies, float))
    xc = np.atleast_1d(np.asarray(x_centres, float))
    offs = spot_offsets(spot_diameter_um * 1e-6)
    pts = xc[:, None] + offs[None, :]
    w = spot_weights(offs[None, :], spot_diameter_um * 1e-6, on_lever=(pts >= 0) & (pts <= probe.length))
    bm = BeamModel(probe, contact, model, 1.0)
    amps = np.array([d.amplitudes() for d in drives.values()])
    flat = np.clip(pts, 0.0, probe.length).ravel() / probe.length
    fld = bm.fields(2 * np.pi * f, flat, amps, orders=(0, 1) if detection == "slope" else (0,))
    if detection == "slope":
        sig = fld[1] * obd_calibration(probe, xc).repeat(offs.size)[None, None, :]
    else:
        sig = fld[0]
    sig = sig.reshape(f.size, len(drives), xc.size, offs.size)
    avg = np.einsum("fcxo,xo->fcx", sig, w)
    return {name: avg[:, i, :] for i, name in enumerate(drives)}


def refined_min(fun, x: np.ndarray, y: np.ndarray) -> float:
    """Position of the minimum of fun (sampled as y on x), polished with a bounded Brent search."""
    from scipy.optimize import minimize_scalar

    i = int(np.argmin(y))
    if i <= 0 or i >= x.size - 1:
        return float(x[i])
    r = minimize_scalar(fun, bounds=(x[i - 1], x[i + 1]), method="bounded", options={"xatol": 1e-7})
    return float(r.x)


def refined_zero(fun, x: np.ndarray, y: np.ndarray) -> float | None:
    """First sign change of fun (sampled as y on x), polished with brentq."""
    from scipy.optimize import brentq

    s = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) <= 0)
    if s.size == 0:
        return None
    i = s[0]
    if y[i] == 0:
        return float(x[i])
    return float(brentq(fun, x[i], x[i + 1], xtol=1e-9))
