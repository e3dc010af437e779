"""Detected response per unit drive, two-frequency DHO fit (DART), and laser-position errors.

- :func:`channel_sensitivities`: for each excitation channel, the displacement (interferometer)
  and the optical-beam-deflection signal at a laser position, per unit drive: pm/pm for d1, d2 and
  u0, pm/nN for f0, pm/V² for the body electrostatic load. OBD converts slope to an apparent
  displacement with the static optical-lever calibration C(x) = z(x_c)/z′(x) of a lever pressed at
  the tip (a force curve on a hard sample), C = 2x_c/(3) at x = x_c.
- :func:`dho_two_frequency`: re-export of :func:`nullspot.dho.damped_oscillator_from_two_frequencies`
  (DHO parameters from amplitude and phase at two frequencies, DART), kept for callers.
- :func:`laser_position_error`: near an ESBS, the apparent piezoresponse error versus laser
  position (pm/V per µm and %/µm) and the effect of a finite Gaussian spot.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..dho import damped_oscillator_from_two_frequencies as dho_two_frequency  # noqa: F401 (re-export)
from ..drive import CHANNELS, Drive
from ..errors import ParameterError
from ..nulls import QUASISTATIC_HZ
from ..probe import Probe
from ..response import solve
from ..spot import spot_weights
from .provenance import labelled

_UNIT_DRIVES = {"d1": (Drive(sample_normal=1e-12), "pm/pm"), "d2": (Drive(sample_lateral=1e-12), "pm/pm"),
                "f0": (Drive(tip_force=1e-9), "pm/nN"), "electrostatic": (Drive(ac_voltage=1.0, potential_difference=1.0), "pm/V^2"),
                "u0": (Drive(base_displacement=1e-12), "pm/pm"), "f0_lateral": (Drive(tip_lateral_force=1e-9), "pm/nN")}


def obd_calibration(probe: Probe, x: np.ndarray) -> np.ndarray:
    """Static optical-lever factor C(x) = z(x_c)/z′(x) for a point load at the contact (m/rad)."""
    x = np.asarray(x, float)
    xc = probe.contact_position
    with np.errstate(divide="ignore"):
        inner = 2 * xc**3 / (3 * x * (2 * xc - x))  # z = P x²(3x_c − x)/6EI for x ≤ x_c
    outer = (xc**3 / 3) / (xc**2 / 2) * np.ones_like(x)  # beyond x_c the statically loaded lever is straight
    return np.where(x <= xc, inner, outer)


def channel_sensitivities(probe: Probe, contact: Contact, frequencies: np.ndarray, x: np.ndarray,
                          model: str = "m4") -> xr.Dataset:
    """Complex detected response per unit drive for each channel, displacement and OBD."""
    f = np.atleast_1d(np.asarray(frequencies, float))
    x = np.atleast_1d(np.asarray(x, float))
    cal = obd_calibration(probe, x)
    disp, obd = [], []
    for name in CHANNELS:
        drive, _ = _UNIT_DRIVES[name]
        ds = solve(probe, contact, drive, f, x, model, orders=(0, 1))
        disp.append(ds.z.values / 1e-12)  # pm per unit (pm, nN, V²)
        obd.append(ds.dz_dx.values * cal[None, :] / 1e-12)
    per_channel = {"units": "pm per unit drive (coordinate unit)"}
    ds = xr.Dataset(
        {"displacement": (("channel", "frequency", "x"), np.array(disp), per_channel),
         "obd_apparent": (("channel", "frequency", "x"), np.array(obd), per_channel)},
        coords={"channel": list(CHANNELS), "frequency": ("frequency", f, {"units": "Hz"}),
                "x": ("x", x, {"units": "m"}), "unit": ("channel", [_UNIT_DRIVES[c][1] for c in CHANNELS])},
    )
    return labelled(ds, probe, contact, model,
                    obd_calibration="C(x) = z(x_c)/z'(x), static point load at the contact")


def laser_position_error(
    probe: Probe,
    contact: Contact,
    model: str = "m4",
    d33_pm_per_v: float = 12.0,
    ac_voltage: float = 1.0,
    potential_difference: float = 1.0,
    frequency: float = QUASISTATIC_HZ,
    spot_diameter_um: float = 4.0,
    x_over_l: np.ndarray | None = None,
) -> xr.Dataset:
    """Apparent piezoresponse (pm/V) vs laser position for a ±d33 sample and its electrostatic error.

    The displacement detected at x is d33·V·T(x) + E(x), with T the response to unit surface
    displacement and E the body-electrostatic response. The error E/V (pm/V) and its gradient are
    reported, absolute and relative to the local piezo signal. A Gaussian spot of 1/e² diameter
    ``spot_diameter_um`` averages the complex signal over the lever.
    """
    if spot_diameter_um <= 0:
        raise ParameterError("spot_diameter_um must be > 0")
    xl = np.linspace(0.8, 1.0, 801) if x_over_l is None else np.asarray(x_over_l, float)
    x = xl * probe.length
    by = solve(probe, contact, Drive.piezo(1.0) + Drive.body_electrostatic(ac_voltage, potential_difference),
               [frequency], x, model, orders=(0,), by_channel=True)
    t = by.z.sel(channel="d1").values[0]  # m per m of surface displacement
    e = by.z.sel(channel="electrostatic").values[0]  # m at the given V_AC, ΔV
    piezo = d33_pm_per_v * t  # pm/V (d33 pm/V × V / V)
    err = e / 1e-12 / ac_voltage  # pm/V
    x_um = x * 1e6
    grad = np.gradient(err.real, x_um)
    rel = 100 * grad / np.abs(piezo)
    w = spot_weights(x_um[None, :] - x_um[:, None], spot_diameter_um)
    spot_err = w @ err
    spot_piezo = w @ piezo
    ds = xr.Dataset(
        {"piezo_pm_per_v": ("x", piezo), "es_error_pm_per_v": ("x", err),
         "es_error_gradient_pm_per_v_per_um": ("x", grad), "es_error_gradient_pct_per_um": ("x", rel),
         "spot_es_error_pm_per_v": ("x", spot_err), "spot_piezo_pm_per_v": ("x", spot_piezo)},
        coords={"x": ("x", x, {"units": "m"}), "x_over_l": ("x", xl)},
    )
    return labelled(ds, probe, contact, model, Drive.body_electrostatic(ac_voltage, potential_difference),
                    d33_pm_per_v=d33_pm_per_v, spot_diameter_um=spot_diameter_um, frequency_hz=frequency)
