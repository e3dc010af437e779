"""What a detector sees: the response averaged over a Gaussian laser spot, as displacement
(interferometer) or as slope converted to an apparent displacement (optical beam deflection)."""

from __future__ import annotations

import numpy as np

from ..contact import Contact
from ..defaults import DETECTIONS
from ..drive import Drive
from ..probe import Probe
from ..solver import BeamModel
from ..spot import lever_coverage, spot_offsets, spot_weights
from ..studies.sensitivity import obd_calibration

__all__ = ["DETECTIONS", "detect", "detect_with_basis", "refined_min", "refined_zero", "spot_basis"]


def _spot_samples(probe: Probe, spot_diameter_um: float, xc: np.ndarray):
    """(offsets, sample positions x/L clipped to the lever (centre-major), weights (centre, offset)) of
    the spot at centres ``xc``; a sample's weight falls continuously to zero as its cell leaves the
    lever (:func:`nullspot.spot.lever_coverage`)."""
    offs = spot_offsets(spot_diameter_um * 1e-6)
    pts = xc[:, None] + offs[None, :]
    cover = lever_coverage(pts, probe.length, float(offs[1] - offs[0]))
    w = spot_weights(offs[None, :], spot_diameter_um * 1e-6, on_lever=cover)
    return offs, np.clip(pts, 0.0, probe.length).ravel() / probe.length, w


def detect(probe: Probe, contact: Contact, model: str, detection: str, spot_diameter_um: float,
           frequencies: np.ndarray, x_centres: np.ndarray, drives: dict[str, Drive],
           normal_stiffness: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Detected apparent displacement (m) per drive, shape (frequency, centre).

    The spot is a Gaussian of 1/e² diameter ``spot_diameter_um`` (σ = d/4), truncated to the
    lever (light falling beyond the free end is not reflected; continuously, sample by sample, see
    :func:`nullspot.spot.lever_coverage`) and renormalised.
    ``normal_stiffness`` (one k1 per centre, k2/k1 as in ``contact``): the contact stiffness at
    each centre's acquisition (a stiffness drifting along a sweep), one solve per centre.
    """
    f = np.atleast_1d(np.asarray(frequencies, float))
    xc = np.atleast_1d(np.asarray(x_centres, float))
    if normal_stiffness is not None:
        return _detect_per_centre(probe, contact, model, detection, spot_diameter_um, f, xc, drives,
                                  np.asarray(normal_stiffness, float))
    offs, flat, w = _spot_samples(probe, spot_diameter_um, xc)
    amps = np.array([d.amplitudes() for d in drives.values()])
    bm = BeamModel(probe, contact, model, 1.0)
    fld = bm.fields(2 * np.pi * f, flat, amps, orders=(0, 1) if detection == "slope" else (0,))
    if detection == "slope":
        sig = fld[1] * obd_calibration(probe, xc).repeat(offs.size)[None, None, :]
    else:
        sig = fld[0]
    sig = sig.reshape(f.size, len(drives), xc.size, offs.size)
    avg = np.einsum("fcxo,xo->fcx", sig, w)
    return {name: avg[:, i, :] for i, name in enumerate(drives)}


def spot_basis(probe: Probe, contact: Contact, model: str, detection: str, spot_diameter_um: float,
               frequencies: np.ndarray, x_centres: np.ndarray) -> np.ndarray:
    """Detected signal per unit solution state, (centre, frequency, N_STATE): the spot average of
    :meth:`nullspot.solver.BeamModel.state_basis` (times the optical-lever factor for slope).

    It depends on the probe, the frequencies and the centres, not on the contact stiffness or
    damping: :func:`detect_with_basis` turns it into :func:`detect`'s signal for any contact with
    one small solve. ``contact`` only fixes the beam model's layout (its k, c are not used).
    """
    f = np.atleast_1d(np.asarray(frequencies, float))
    xc = np.atleast_1d(np.asarray(x_centres, float))
    offs, flat, w = _spot_samples(probe, spot_diameter_um, xc)
    order = 1 if detection == "slope" else 0
    b = BeamModel(probe, contact, model, 1.0).state_basis(2 * np.pi * f, flat, orders=(order,))[order]
    out = np.einsum("fsxo,xo->xfs", b.reshape(f.size, b.shape[1], xc.size, offs.size), w)
    if detection == "slope":
        out *= obd_calibration(probe, xc)[:, None, None]
    return out


def detect_with_basis(basis: np.ndarray, probe: Probe, contact: Contact, model: str, frequencies: np.ndarray,
                      drives: dict[str, Drive], normal_stiffness: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """:func:`detect` from a :func:`spot_basis` of the same probe, frequencies and centres: per drive
    (frequency, centre). ``normal_stiffness``: one k1 per centre (k2/k1 as in ``contact``), all
    solved in one batched call."""
    f = np.atleast_1d(np.asarray(frequencies, float))
    n_x = basis.shape[0]
    amps = np.array([d.amplitudes() for d in drives.values()])
    omega = 2 * np.pi * f
    if normal_stiffness is None:
        bm = BeamModel(probe, contact, model, 1.0)
    else:
        k1 = np.asarray(normal_stiffness, float)
        if k1.shape != (n_x,):
            raise ValueError(f"normal_stiffness needs one value per centre ({n_x}), got shape {k1.shape}")
        ratio = contact.k2 / contact.normal_stiffness if contact.normal_stiffness > 0 else 0.0
        bm = BeamModel(probe, contact, model, 1.0, normal_stiffness=k1, lateral_stiffness=ratio * k1)
        omega = np.broadcast_to(omega, (n_x, f.size))
    state = bm.solution(omega, amps).state()  # ([centre,] frequency, drive, N_STATE)
    spec = "xfds,xfs->fdx" if normal_stiffness is not None else "fds,xfs->fdx"
    avg = np.einsum(spec, state, basis)
    return {name: avg[:, i, :] for i, name in enumerate(drives)}


def _detect_per_centre(probe, contact, model, detection, spot_diameter_um, f, xc, drives, k1):
    """:func:`detect` with one contact stiffness per centre (k2/k1 kept): one batched solve."""
    if k1.shape != xc.shape:
        raise ValueError(f"normal_stiffness needs one value per centre ({xc.size}), got shape {k1.shape}")
    basis = spot_basis(probe, contact, model, detection, spot_diameter_um, f, xc)
    return detect_with_basis(basis, probe, contact, model, f, drives, k1)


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
