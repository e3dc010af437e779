"""DC ramp (Fig. S3), probe design (Fig. S11) and rebound/separation trade-off (Fig. S17)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..studies.calibration import rebound_curve
from ..studies.dc_ramp import dc_ramp
from ..studies.design import design_study
from .common import ELASTIC_LABEL, GREEN, elastic, mark_contact, multi75, new, suptitle
from .stiffness import _branch, _sweep


def figS3():
    probe = multi75()
    ramp = dc_ramp(probe, elastic(5e3), "m4")
    fig, (a, b) = new(1, 2, figsize=(11, 4))
    xl = ramp.x_over_l.values
    cmap = __import__("matplotlib").colormaps["coolwarm"]
    for i, v in enumerate(ramp.bias.values):
        a.plot(xl, ramp.z_amplitude.values[i] * 1e12, color=cmap(i / (ramp.sizes["bias"] - 1)), lw=1)
    mark_contact(a, ramp.attrs["contact_x_over_l"], overhang=False)
    a.axvline(ramp.attrs["pinch_x_over_l"], color=GREEN, lw=1.5, label=f"DC pinch ({ramp.attrs['pinch_from_end_um']:.2f} µm from end)")
    a.axvline(ramp.attrs["d_esbs_x_over_l"], color="k", ls="--", lw=0.8, label=f"direct D-ESBS ({ramp.attrs['d_esbs_from_end_um']:.2f} µm)")
    a.axvline(ramp.attrs["d_ns_x_over_l"], color="tab:orange", ls="--", label=f"D-NS ({ramp.attrs['d_ns_from_end_um']:.2f} µm)")
    a.set_xlim(0.9, 1.0)
    a.set_ylim(0, None)
    a.set_xlabel("x/L")
    a.set_ylabel("|z| at 30 kHz (pm)")
    a.set_title("(a) profiles for V_DC − V_CPD = −6…+6 V (blue→red), k1 = 5 kN/m")
    a.legend(fontsize=7)
    sw = _sweep(probe, "cone-full", (1e2, 1e6), 40)
    _branch(b, sw, "d_esbs", color="k", label="D-ESBS")
    _branch(b, sw, "d_ns", color="tab:orange", label="D-NS")
    b.axhline(probe.tip_setback * 1e6, color="0.4", ls=":", label="contact")
    b.axvline(5e3, color="0.6", lw=0.8)
    b.set_xlabel("k1 (N/m)")
    b.set_ylabel("distance from the free end (µm)")
    b.set_title("(b) D-ESBS and D-NS vs k1 (× no interior point)")
    b.legend(fontsize=7)
    suptitle(fig, "Fig. S3 locating the D-ESBS by DC-bias ramp (piezo d1 = 3 pm + body ES, V_AC = 1 V)", ELASTIC_LABEL)
    return fig, ramp.assign_attrs(figure="figS3")


def figS11():
    base = multi75()
    axes_spec = [("tip_height", np.linspace(2e-6, 50e-6, 25), 1e6, "tip height H (µm)", base.tip_height),
                 ("tilt", np.radians(np.linspace(0, 20, 21)), 180 / np.pi, "tilt φ (deg)", base.tilt),
                 ("tip_setback", np.linspace(0.5e-6, 25e-6, 25), 1e6, "overhang Δx (µm)", base.tip_setback)]
    fig, axes = new(2, 3, figsize=(12, 6))
    parts = {}
    for col, (name, values, scale, label, base_value) in enumerate(axes_spec):
        ds = design_study(base, {name: values}, elastic(1e4), "m4", workers=1)
        parts[name] = ds
        v = values * scale
        top, bot = axes[0, col], axes[1, col]
        inner = ds.d_esbs_kind.values == "interior"
        top.plot(v, ds.d_ns_from_end_um, color="tab:red", label="D-NS")
        top.plot(v, np.where(inner, ds.d_esbs_from_end_um, np.nan), color="tab:blue", label="D-ESBS")
        top.plot(v[~inner], ds.d_esbs_from_end_um.values[~inner], "x", color="tab:blue", label="no interior D-ESBS")
        top.plot(v, ds.contact_from_end_um, color=GREEN, ls=":", label="contact / tip")
        bot.plot(v, np.abs(ds.separation_um), color="k")
        for ax in (top, bot):
            ax.axvline(base_value * scale, color="0.6", lw=1)
            ax.set_xlabel(label)
        top.set_ylabel("distance from the free end (µm)")
        bot.set_ylabel("|D-NS − D-ESBS| (µm)")
        top.legend(fontsize=7)
    suptitle(fig, "Fig. S11 probe-geometry design study at k* = 10 kN/m (grey: Multi75E-G base)", ELASTIC_LABEL)
    out = xr.merge([d.rename({k: f"{n}_{k}" for k in d.data_vars}) for n, d in parts.items()], compat="override")
    return fig, out.assign_attrs(figure="figS11")


def figS17():
    probe = multi75()
    k_star = 1e5
    scalar = rebound_curve(probe, k_star, np.geomspace(30, 3e6, 30), "k2")
    cone = rebound_curve(probe, k_star, np.geomspace(30, 3e6, 30), "kcone")
    fig, (a, b) = new(1, 2, figsize=(11, 4))
    for ax, ds, lab, key in ((a, scalar, "scalar lateral spring k2 (rigid tip)", "k2"),
                             (b, cone, "explicit cone k_cone (k1 = k2 = k*)", "kcone")):
        sc = ax.scatter(ds.rebound, ds.separation_um, c=np.log10(ds[key]), cmap="viridis")
        fig.colorbar(sc, ax=ax, label=f"log10 {key} (N/m)")
        ax.axvspan(0.15, 0.19, color=GREEN, alpha=0.2, label="FE rebound ≈ 0.17")
        ax.set_xlabel("on-resonance rebound |z(L)|/max")
        ax.set_ylabel("D-NS − D-ESBS (µm)")
        ax.set_title(f"({'a' if key == 'k2' else 'b'}) {lab}")
        ax.legend(fontsize=7)
    suptitle(fig, f"Fig. S17 rebound vs D-NS/D-ESBS separation at k* = {k_star:g} N/m", "m3 (a) and m4 (b)")
    out = xr.Dataset({"scalar_rebound": ("k2", scalar.rebound.values), "scalar_separation_um": ("k2", scalar.separation_um.values),
                      "cone_rebound": ("kcone", cone.rebound.values), "cone_separation_um": ("kcone", cone.separation_um.values)},
                     coords={"k2": scalar.k2, "kcone": cone.kcone}, attrs={"figure": "figS17", "k_star": k_star})
    return fig, out
