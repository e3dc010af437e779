"""Frequency–position maps (Fig. 2A) and normalised on/off-resonance profiles (Fig. 2B)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..drive import Drive
from ..errors import ParameterError
from ..nulls import ES_UNIT, QUASISTATIC_HZ, OperatingPoints, operating_points, operating_points_batch
from ..probe import Probe
from ..resonance import PIEZO_UNIT, resonances
from ..response import solve
from ..solver import BeamModel
from .provenance import labelled


def frequency_position_map(
    probe: Probe,
    contact: Contact,
    model: str = "m4",
    drive: Drive | None = None,
    f_range: tuple[float, float] | None = None,
    n_frequencies: int = 400,
    n_positions: int = 600,
    zoom: tuple[float, float] = (0.8, 1.0),
    ops: OperatingPoints | None = None,
) -> xr.Dataset:
    """Amplitude and phase of slope (full lever) and displacement (full lever and near-tip zoom).

    Default drive: piezo (d1 = 3 pm); default band: 0.5–1.5 f_CR. Markers in attrs: f_cr_hz,
    contact_x_over_l, s_ns_x_over_l, d_ns_x_over_l (NaN unless interior). ``ops``: this probe's,
    contact's and model's operating points when already known (e.g. from a batch over contacts).
    """
    if n_frequencies < 2 or n_positions < 2:
        raise ParameterError("a map needs at least 2 frequencies and 2 positions")
    if not (0.0 <= zoom[0] < zoom[1] <= 1.0):
        raise ParameterError(f"zoom must satisfy 0 ≤ start < end ≤ 1 in x/L, got {zoom}")
    drive = drive or Drive.piezo()
    ops = operating_points(probe, contact, model) if ops is None else ops
    f_cr = ops.resonance.frequency
    lo, hi = f_range if f_range is not None else (0.5 * f_cr, 1.5 * f_cr)
    if not (0 < lo < hi):
        raise ParameterError(f"frequency range must satisfy 0 < f_min < f_max, got {lo:g}:{hi:g} Hz")
    f = np.linspace(lo, hi, n_frequencies)
    L = probe.length
    x = np.linspace(0.0, L, n_positions)
    xz = np.linspace(zoom[0] * L, zoom[1] * L, n_positions // 2)
    full = solve(probe, contact, drive, f, x, model, orders=(0, 1))
    near = solve(probe, contact, drive, f, xz, model, orders=(0,))
    ds = xr.Dataset(
        {
            "slope_amplitude": (("frequency", "x"), np.abs(full.dz_dx.values), {"units": "rad"}),
            "slope_phase": (("frequency", "x"), np.degrees(np.angle(full.dz_dx.values)), {"units": "deg"}),
            "z_amplitude": (("frequency", "x"), np.abs(full.z.values), {"units": "m"}),
            "z_phase": (("frequency", "x"), np.degrees(np.angle(full.z.values)), {"units": "deg"}),
            "z_zoom_amplitude": (("frequency", "x_zoom"), np.abs(near.z.values), {"units": "m"}),
            "z_zoom_phase": (("frequency", "x_zoom"), np.degrees(np.angle(near.z.values)), {"units": "deg"}),
        },
        coords={"frequency": ("frequency", f, {"units": "Hz"}), "x": ("x", x, {"units": "m"}),
                "x_zoom": ("x_zoom", xz, {"units": "m"})},
    )

    def marker(p):
        return p.x_over_l if p.kind == "interior" else float("nan")

    return labelled(ds, probe, contact, model, drive, **{
        "f_cr_hz": f_cr, "contact_x_over_l": ops.contact_x_over_l, "s_ns_x_over_l": marker(ops.s_ns),
        "d_ns_x_over_l": marker(ops.d_ns), "d_esbs_x_over_l": marker(ops.d_esbs), "s_esbs_x_over_l": marker(ops.s_esbs)})


def field_at(bm: BeamModel, frequency: np.ndarray, x_over_l: np.ndarray, amplitudes: np.ndarray = PIEZO_UNIT,
             order: int = 0) -> np.ndarray:
    """d^order z/dx^order (SI, complex) at x/L for every batch entry of ``bm`` at its own frequency (Hz),
    shape (batch, x): one batched solve."""
    nb = bm.batch_size
    omega = 2 * np.pi * np.broadcast_to(np.asarray(frequency, float), (nb,))
    out = bm.fields(omega[:, None] if nb > 1 else omega, np.asarray(x_over_l, float), amplitudes[None], orders=(order,))
    return out[order].reshape(nb, -1)


def resonant_profiles(bm: BeamModel, x_over_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f_CR (Hz) and |z(x/L)| at f_CR under the piezo drive (m per m of d1), per batch entry of ``bm``."""
    f = np.array([r.frequency for r in resonances(bm)])
    return f, np.abs(field_at(bm, f, x_over_l))


def normalized_profiles(
    probe: Probe,
    stiffnesses: list[float],
    model: str = "m4",
    contact: Contact | None = None,
    quasistatic_hz: float = QUASISTATIC_HZ,
    n_positions: int = 600,
) -> xr.Dataset:
    """|z|/max on resonance (piezo) and at the quasistatic frequency (body electrostatics) per k*.

    ``contact`` is a template (isotropic elastic-tip contact by default); k1 = k2·(k2/k1) per k*.
    One batch over the stiffnesses (operating points and both profiles).
    """
    template = contact or Contact.isotropic(1.0)
    x = np.linspace(0.0, probe.length, n_positions)
    contacts = []
    for k in stiffnesses:
        c = template.replace(normal_stiffness=k)
        if template.lateral_ratio is None and template.lateral_stiffness is not None:
            c = c.replace(lateral_stiffness=template.lateral_stiffness)
        contacts.append(c)
    bm = BeamModel(probe, template, model, normal_stiffness=np.array([c.normal_stiffness for c in contacts]),
                   lateral_stiffness=np.array([c.k2 for c in contacts]))
    ops = operating_points_batch(bm, quasistatic_hz=quasistatic_hz)
    fcr = np.array([o.resonance.frequency for o in ops])
    zr = np.abs(field_at(bm, fcr, x / probe.length))
    zq = np.abs(field_at(bm, quasistatic_hz, x / probe.length, ES_UNIT))
    dns = [o.d_ns.x_over_l if o.d_ns.kind == "interior" else np.nan for o in ops]
    desbs = [o.d_esbs.x_over_l if o.d_esbs.kind == "interior" else np.nan for o in ops]
    ds = xr.Dataset(
        {"on_resonance": (("k_star", "x"), zr / zr.max(axis=1, keepdims=True),
                          {"units": "1", "long_name": "|z|/max at f_CR, piezo drive"}),
         "off_resonance": (("k_star", "x"), zq / zq.max(axis=1, keepdims=True),
                           {"units": "1", "long_name": f"|z|/max at {quasistatic_hz:g} Hz, body electrostatic drive"}),
         "d_ns_x_over_l": ("k_star", np.array(dns)), "d_esbs_x_over_l": ("k_star", np.array(desbs)),
         "f_cr_hz": ("k_star", fcr, {"units": "Hz"})},
        coords={"k_star": ("k_star", np.asarray(stiffnesses, float), {"units": "N/m"}),
                "x": ("x", x, {"units": "m"}), "x_over_l": ("x", x / probe.length)},
    )
    return labelled(ds, probe, template, model, None, contact_x_over_l=probe.contact_position / probe.length,
                    quasistatic_hz=quasistatic_hz)
