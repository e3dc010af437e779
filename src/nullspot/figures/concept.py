"""Fig. 1b–e: quasistatic vs on-resonance slope and displacement for piezo, body-ES and combined drive."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..drive import Drive
from ..nulls import operating_points
from ..response import solve
from .common import FIG1_CONTACT, FIG1_LABEL, GREEN, mark_contact, multi75, new, suptitle, vline


def _signed(v: np.ndarray) -> np.ndarray:
    """Project on the phase of the largest value and normalise: a signed, comparable profile."""
    i = np.argmax(np.abs(v))
    s = (v * np.exp(-1j * np.angle(v[i]))).real
    return s / np.max(np.abs(s))


def fig1():
    probe = multi75()
    ops = operating_points(probe, FIG1_CONTACT, "m3")
    f_cr, f_qs = ops.resonance.frequency, ops.quasistatic_hz
    # Table S2, Fig. 1: piezo d1 = 3 pm; body ES V_AC = 3 V, ΔV = 1 V; local ES f0 = 100 pN
    piezo = Drive.piezo(3e-12)
    body = Drive.body_electrostatic(3.0, 1.0)
    combined = piezo + body + Drive(tip_force=100e-12)
    x = np.linspace(0, probe.length, 1201)
    xl = x / probe.length
    data = {}
    for tag, f in (("off", f_qs), ("on", f_cr)):
        for name, d in (("piezo", piezo), ("body_es", body), ("combined", combined)):
            ds = solve(probe, FIG1_CONTACT, d, [f], x, "m3", orders=(0, 1))
            data[f"{tag}_{name}_z"] = ds.z.values[0]
            data[f"{tag}_{name}_slope"] = ds.dz_dx.values[0]
    fig, axes = new(4, 2, figsize=(10, 7.2), gridspec_kw={"height_ratios": [4, 0.45, 4, 0.45]})
    panels = [("b", "off", "slope", ops.s_esbs, "S-ESBS", (0, 1), 0, 0),
              ("c", "on", "slope", ops.s_ns, "S-NS", (0, 1), 0, 1),
              ("d", "off", "z", ops.d_esbs, "D-ESBS", (0.85, 1), 2, 0),
              ("e", "on", "z", ops.d_ns, "D-NS", (0.85, 1), 2, 1)]
    for letter, tag, q, point, label, xlim, row, col in panels:
        ax, strip = axes[row, col], axes[row + 1, col]
        mark_contact(ax, ops.contact_x_over_l)
        for name, style in (("piezo", dict(color="k")), ("body_es", dict(color="tab:red")),
                            ("combined", dict(color="tab:blue", ls="--"))):
            ax.plot(xl, _signed(data[f"{tag}_{name}_{q}"]), lw=1.3, label=name.replace("_", " "), **style)
        vline(ax, point.x_over_l if point.kind == "interior" else None, color=GREEN, ls="--", lw=1.4, label=label)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xlim(*xlim)
        what = "slope ∂z/∂x" if q == "slope" else "displacement z"
        when = f"off resonance ({f_qs / 1e3:g} kHz)" if tag == "off" else f"on resonance (f_CR = {f_cr / 1e3:.1f} kHz)"
        ax.set_title(f"({letter}) {what}, {when}")
        ax.set_ylabel("normalised in-phase response")
        ax.legend(loc="lower left" if q == "slope" else "upper left", ncol=2)
        mag = np.abs(data[f"{tag}_combined_{q}"])
        sel = (xl >= xlim[0]) & (xl <= xlim[1])
        strip.imshow(mag[sel][None, :] / mag[sel].max(), aspect="auto", cmap="magma",
                     extent=(xl[sel][0], xl[sel][-1], 0, 1))
        strip.set_yticks([])
        strip.set_xlabel("x/L (combined drive: |signal|, bright = large)")
    suptitle(fig, "Fig. 1b–e (Multi75E-G, Table S1/S2)", FIG1_LABEL)
    ds = xr.Dataset({k: ("x", np.abs(v), {"long_name": f"|{k}|"}) for k, v in data.items()},
                    coords={"x": ("x", x, {"units": "m"}), "x_over_l": ("x", xl)},
                    attrs={"figure": "fig1", "f_cr_hz": f_cr, "quasistatic_hz": f_qs, "contact": FIG1_LABEL,
                           "s_esbs_x_over_l": ops.s_esbs.x_over_l, "s_ns_x_over_l": ops.s_ns.x_over_l,
                           "d_esbs_x_over_l": ops.d_esbs.x_over_l, "d_ns_x_over_l": ops.d_ns.x_over_l,
                           "contact_x_over_l": ops.contact_x_over_l})
    return fig, ds
