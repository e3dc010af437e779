"""DC-bias ramp (Fig. S3a): the pinch point of quasistatic profiles as V_DC − V_CPD is ramped.

With piezo + body-electrostatic drive the displacement is z(x; ΔV) = z_piezo(x) + ΔV·z_es(x), so
all |z| profiles cross where z_es vanishes — the D-ESBS. The pinch is located as the minimum, over
the displacement window, of the spread of |z| across the ramp, refined on a fine grid.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..drive import Drive
from ..errors import ParameterError
from ..nulls import DISPLACEMENT_WINDOW, QUASISTATIC_HZ, operating_points
from ..probe import Probe
from ..response import solve
from .provenance import labelled


def dc_ramp(
    probe: Probe,
    contact: Contact,
    model: str = "m4",
    bias: np.ndarray | None = None,
    ac_voltage: float = 1.0,
    piezo_amplitude: float = 3e-12,
    quasistatic_hz: float = QUASISTATIC_HZ,
    window: tuple[float, float] = DISPLACEMENT_WINDOW,
    n_positions: int = 2001,
) -> xr.Dataset:
    """Profiles |z(x)| for each bias offset ΔV (default −6…+6 V) and the pinch-point D-ESBS."""
    bias = np.linspace(-6.0, 6.0, 13) if bias is None else np.asarray(bias, float)
    if bias.size < 2:
        raise ParameterError("a DC ramp needs at least two bias values")
    x = np.linspace(0.0, probe.length, n_positions)
    drive = Drive.piezo(piezo_amplitude) + Drive.body_electrostatic(ac_voltage, 1.0)
    by = solve(probe, contact, drive, [quasistatic_hz], x, model, orders=(0,), by_channel=True)
    zp = by.z.sel(channel="d1").values[0]
    ze = by.z.sel(channel="electrostatic").values[0]  # per volt of ΔV
    prof = np.abs(zp[None, :] + bias[:, None] * ze[None, :])
    xl = x / probe.length
    sel = (xl >= window[0]) & (xl <= window[1])
    spread = prof.std(axis=0)
    i = np.argmin(np.where(sel, spread, np.inf))
    ops = operating_points(probe, contact, model, quasistatic_hz=quasistatic_hz)
    ds = xr.Dataset(
        {"z_amplitude": (("bias", "x"), prof, {"units": "m"}), "spread": ("x", spread, {"units": "m"})},
        coords={"bias": ("bias", bias, {"units": "V", "long_name": "V_DC − V_CPD"}),
                "x": ("x", x, {"units": "m"}), "x_over_l": ("x", xl)},
    )
    return labelled(ds, probe, contact, model, drive, **{"k1": contact.normal_stiffness, "quasistatic_hz": quasistatic_hz,
                     "pinch_x_over_l": float(xl[i]), "pinch_from_end_um": float((1 - xl[i]) * probe.length * 1e6),
                     "d_esbs_x_over_l": ops.d_esbs.x_over_l, "d_esbs_from_end_um": ops.d_esbs.from_end_um,
                     "d_esbs_kind": ops.d_esbs.kind, "d_ns_x_over_l": ops.d_ns.x_over_l,
                     "d_ns_from_end_um": ops.d_ns.from_end_um, "contact_x_over_l": ops.contact_x_over_l,
                     "grid_step_um": float(probe.length / (n_positions - 1) * 1e6)})
