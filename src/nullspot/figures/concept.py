"""Fig. 1b–e: quasistatic vs on-resonance slope and displacement for piezo, body-ES and combined drive."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..drive import Drive
from ..nulls import operating_points
from ..response import solve
from .common import FIG1_CONTACT, FIG1_LABEL, GREEN, attr, finish, mark_contact, multi75, new, suptitle, vline

DRIVES = ("piezo", "body_es", "combined")
#: (letter, resonance tag, quantity, operating point, label, x/L range)
PANELS = (("b", "off", "slope", "s_esbs", "S-ESBS", (0.0, 1.0)), ("c", "on", "slope", "s_ns", "S-NS", (0.0, 1.0)),
          ("d", "off", "z", "d_esbs", "D-ESBS", (0.85, 1.0)), ("e", "on", "z", "d_ns", "D-NS", (0.85, 1.0)))


def _signed(v: np.ndarray) -> np.ndarray:
    """Project on the phase of the largest value and normalise: a signed, comparable profile."""
    i = np.argmax(np.abs(v))
    s = (v * np.exp(-1j * np.angle(v[i]))).real
    return s / np.max(np.abs(s))


def data_fig1() -> xr.Dataset:
    probe = multi75()
    ops = operating_points(probe, FIG1_CONTACT, "m3")
    f_cr, f_qs = ops.resonance.frequency, ops.quasistatic_hz
    # Table S2, Fig. 1: piezo d1 = 3 pm; body ES V_AC = 3 V, ΔV = 1 V; local ES f0 = 100 pN
    piezo = Drive.piezo(3e-12)
    body = Drive.body_electrostatic(3.0, 1.0)
    drives = {"piezo": piezo, "body_es": body, "combined": piezo + body + Drive(tip_force=100e-12)}
    x = np.linspace(0, probe.length, 1201)
    data = {}
    for tag, f in (("off", f_qs), ("on", f_cr)):
        for name, d in drives.items():
            ds = solve(probe, FIG1_CONTACT, d, [f], x, "m3", orders=(0, 1))
            for q, v, unit in (("z", ds.z.values[0], "m"), ("slope", ds.dz_dx.values[0], "1")):
                data[f"{tag}_{name}_{q}"] = ("x", _signed(v), {"units": "1", "long_name": (
                    f"{q} in phase with its largest value, normalised ({name}, {tag} resonance)")})
                if name == "combined":
                    data[f"{tag}_{name}_{q}_amplitude"] = ("x", np.abs(v), {"units": unit, "long_name": (
                        f"|{q}|, combined drive ({tag} resonance): the strip under the panel")})
    ds = xr.Dataset(data, coords={"x": ("x", x, {"units": "m"}), "x_over_l": ("x", x / probe.length, {"units": "1"})})
    points = {f"{p}_x_over_l": (ops_p.x_over_l if ops_p.kind == "interior" else np.nan)
              for p, ops_p in (("s_esbs", ops.s_esbs), ("s_ns", ops.s_ns), ("d_esbs", ops.d_esbs), ("d_ns", ops.d_ns))}
    panels = {letter: f"{'slope' if q == 'slope' else 'displacement'} {tag} resonance, {label} marked"
              for letter, tag, q, _, label, _ in PANELS}
    return finish(ds, "fig1", panels, f_cr_hz=f_cr, quasistatic_hz=f_qs, contact=FIG1_LABEL,
                  contact_x_over_l=ops.contact_x_over_l, **points)


def draw_fig1(ds: xr.Dataset):
    fig, axes = new(4, 2, figsize=(10, 7.2), gridspec_kw={"height_ratios": [4, 0.45, 4, 0.45]})
    xl = ds.x_over_l.values
    f_cr, f_qs = attr(ds, "f_cr_hz"), attr(ds, "quasistatic_hz")
    styles = {"piezo": dict(color="k", lw=2.6, alpha=0.55, zorder=2),
              "body_es": dict(color="tab:red", lw=1.3, zorder=3),
              "combined": dict(color="tab:blue", ls="--", lw=1.2, zorder=4)}
    for i, (letter, tag, q, point, label, xlim) in enumerate(PANELS):
        row, col = 2 * (i // 2), i % 2
        ax, strip = axes[row, col], axes[row + 1, col]
        mark_contact(ax, attr(ds, "contact_x_over_l"))
        for name in DRIVES:
            ax.plot(xl, ds[f"{tag}_{name}_{q}"].values, label=name.replace("_", " "), **styles[name])
        vline(ax, attr(ds, f"{point}_x_over_l"), color=GREEN, ls="--", lw=1.4, label=label)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xlim(*xlim)
        what = "slope ∂z/∂x" if q == "slope" else "displacement z"
        when = f"off resonance ({f_qs / 1e3:g} kHz)" if tag == "off" else f"on resonance (f_CR = {f_cr / 1e3:.1f} kHz)"
        ax.set_title(f"({letter}) {what}, {when}")
        ax.set_ylabel("normalised in-phase response")
        ax.legend(loc="lower left" if q == "slope" else "upper left", ncol=2)
        mag = ds[f"{tag}_combined_{q}_amplitude"].values
        sel = (xl >= xlim[0]) & (xl <= xlim[1])
        strip.imshow(mag[sel][None, :] / mag[sel].max(), aspect="auto", cmap="magma",
                     extent=(xl[sel][0], xl[sel][-1], 0, 1))
        strip.set_yticks([])
        strip.set_xlabel("x/L (combined drive: |signal|, bright = large)")
    suptitle(fig, "Fig. 1b–e (Multi75E-G, Table S1/S2)", str(ds.attrs["contact"]))
    return fig
