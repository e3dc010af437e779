"""Stiffness-dependence figures: Fig. 2A–C, S9, S10."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..studies.calibration import calibrate_cone, rebound_curve
from ..studies.maps import frequency_position_map, normalized_profiles
from ..studies.sweeps import SweepSpec, stiffness_sweep
from .common import ELASTIC_LABEL, GREEN, elastic, mark_contact, multi75, new, suptitle

K_FIG2 = (1e2, 1e3, 1e4, 1e6)


def fig2a():
    probe = multi75()
    fig, axes = new(4, 4, figsize=(12, 11))
    parts = []
    for row, k in enumerate(K_FIG2):
        ds = frequency_position_map(probe, elastic(k), "m4", n_frequencies=241, n_positions=300)
        parts.append(ds.expand_dims(k_star=[k]).drop_vars(["x", "x_zoom", "frequency"]))
        f = ds.frequency.values / 1e3
        xl = ds.x.values / probe.length
        xz = ds.x_zoom.values / probe.length
        fcr = ds.attrs["f_cr_hz"] / 1e3
        specs = [(ds.slope_amplitude.values, xl, "slope amplitude, full lever", True),
                 (ds.slope_phase.values, xl, "slope phase, full lever", False),
                 (ds.z_zoom_amplitude.values, xz, "displacement amplitude, near tip", True),
                 (ds.z_zoom_phase.values, xz, "displacement phase, near tip", False)]
        for col, (v, xx, title, log) in enumerate(specs):
            ax = axes[row, col]
            img = np.log10(np.maximum(v, 1e-5 * v.max())) if log else v
            im = ax.pcolormesh(xx, f, img, shading="auto", cmap="viridis" if log else "twilight",
                               vmin=None if log else -180, vmax=None if log else 180, rasterized=True)
            fig.colorbar(im, ax=ax, pad=0.01, label=("log10 rad" if col == 0 else "log10 m") if log else "deg")
            ax.axhline(fcr, color="w", ls=":", lw=1)
            ax.axvline(ds.attrs["contact_x_over_l"], color="w", ls=":", lw=1)
            if col < 2 and np.isfinite(ds.attrs["s_ns_x_over_l"]):
                ax.plot(ds.attrs["s_ns_x_over_l"], fcr, "o", color=GREEN, mec="w", ms=7, label="S-NS")
            if col >= 2 and np.isfinite(ds.attrs["d_ns_x_over_l"]):
                ax.plot(ds.attrs["d_ns_x_over_l"], fcr, "D", color=GREEN, mec="w", ms=7, label="D-NS")
            if row == 0:
                ax.set_title(title)
            ax.set_xlabel("x/L")
            if col == 0:
                ax.set_ylabel(f"k* = {k:g} N/m\ndrive frequency (kHz)")
    suptitle(fig, "Fig. 2A frequency–position maps (piezo drive d1 = 3 pm; dotted: f_CR and tip; ● S-NS, ◆ D-NS)",
             ELASTIC_LABEL)
    return fig, xr.concat(parts, "k_star").assign_attrs(figure="fig2a", contact=ELASTIC_LABEL)


def fig2b():
    probe = multi75()
    ds = normalized_profiles(probe, list(K_FIG2), "m4", Contact.isotropic(1.0, tip_model="cone-full"))
    fig, axes = new(1, 4, figsize=(12, 3.4), sharey=True)
    xl = ds.x_over_l.values
    for ax, k in zip(axes, K_FIG2):
        d = ds.sel(k_star=k)
        mark_contact(ax, ds.attrs["contact_x_over_l"])
        ax.plot(xl, d.on_resonance, color="tab:red", label="on resonance (piezo)")
        ax.plot(xl, d.off_resonance, color="tab:blue", label="30 kHz (body ES)")
        for v, c, lab in ((float(d.d_ns_x_over_l), "tab:red", "D-NS"), (float(d.d_esbs_x_over_l), "tab:blue", "D-ESBS")):
            if np.isfinite(v):
                ax.axvline(v, color=c, ls=":", lw=1.2, label=lab)
        ax.set_xlim(0.8, 1.0)
        ax.set_title(f"k* = {k:g} N/m")
        ax.set_xlabel("x/L")
    axes[0].set_ylabel("|z| / max|z|")
    axes[0].legend(loc="upper left", fontsize=7)
    suptitle(fig, "Fig. 2B normalised displacement profiles near the tip", ELASTIC_LABEL)
    return fig, ds.assign_attrs(figure="fig2b", contact=ELASTIC_LABEL)


def _sweep(probe, tip, k_range=(1e2, 1e6), n=50, ratio=1.0, kcone=2e3):
    spec = SweepSpec(probe, Contact(normal_stiffness=1.0, tip_model=tip, cone_lateral_stiffness=kcone),
                     "m4" if tip != "rigid" else "m3", k2_ratio=ratio)
    return stiffness_sweep(spec, np.geomspace(*k_range, n), workers=1)


def _branch(ax, ds, point, **kw):
    k = ds.k1.values
    y = ds[f"{point}_from_end_um"].values
    inner = ds[f"{point}_kind"].values == "interior"
    line = ax.semilogx(np.where(inner, k, np.nan), np.where(inner, y, np.nan), **kw)[0]
    ax.semilogx(k[~inner], y[~inner], "x", color=line.get_color(), ms=4)


def fig2c():
    probe = multi75()
    ds = _sweep(probe, "cone-full")
    fig, ax = new(figsize=(6, 4))
    _branch(ax, ds, "d_ns", color="tab:red", label="D-NS (resonant)")
    _branch(ax, ds, "d_esbs", color="tab:blue", label="D-ESBS (30 kHz)")
    ax.axhline(probe.tip_setback * 1e6, color="0.4", ls=":", label="contact (tip) position")
    ax.set_xlabel("contact stiffness k* (N/m)")
    ax.set_ylabel("distance from the free end (µm)")
    ax.legend(title="× boundary minimum (no interior point)")
    suptitle(fig, "Fig. 2C migration of D-NS and D-ESBS", ELASTIC_LABEL)
    return fig, ds.assign_attrs(figure="fig2c", contact=ELASTIC_LABEL)


def figS9():
    probe = multi75()
    full = _sweep(probe, "cone-full", (1e2, 1e7), 45)
    scal = _sweep(probe, "cone-scalar", (1e2, 1e7), 45)
    fig, (a, b) = new(1, 2, figsize=(11, 4))
    for ds, ls, lab in ((full, "-", "full 2×2 cone"), (scal, "--", "scalar k2,eff")):
        _branch(a, ds, "d_ns", color="tab:red", ls=ls, label=f"D-NS, {lab}")
        _branch(a, ds, "d_esbs", color="tab:blue", ls=ls, label=f"D-ESBS, {lab}")
        ok = (ds.d_ns_kind.values == "interior") & (ds.d_esbs_kind.values == "interior")
        sep = np.where(ok, ds.d_ns_from_end_um.values - ds.d_esbs_from_end_um.values, np.nan)
        b.semilogx(ds.k1.values, sep, ls=ls, color="k", label=lab)
    a.axhline(probe.tip_setback * 1e6, color="0.4", ls=":", label="contact")
    a.set_xlabel("k* (N/m)")
    a.set_ylabel("distance from the free end (µm)")
    a.legend(fontsize=7)
    a.set_title("(a) D-NS and D-ESBS")
    b.axhline(0, color="0.6", lw=0.7)
    b.set_xlabel("k* (N/m)")
    b.set_ylabel("D-NS − D-ESBS (µm; > 0: D-ESBS nearer the free end)")
    b.set_title("(b) signed separation")
    b.legend()
    suptitle(fig, "Fig. S9 explicit elastic tip vs scalar compliance-limited spring",
             "k1 = k2 = k*, k_cone = 2 kN/m, m4")
    out = xr.concat([full.expand_dims(cone=["full"]), scal.expand_dims(cone=["scalar"])], "cone", join="outer")
    return fig, out.assign_attrs(figure="figS9")


def figS10():
    probe = multi75()
    k2 = np.geomspace(30, 1e5, 30)
    curves = [rebound_curve(probe, ks, k2, "k2") for ks in (1e5, 1e6)]
    cal = calibrate_cone(probe, 0.17, 1e5, "k2")
    fig, (a, b) = new(1, 2, figsize=(11, 4))
    for c, ks, ls in zip(curves, (1e5, 1e6), ("-", "--")):
        a.semilogx(k2, c.rebound, ls=ls, label=f"k* = {ks:g} N/m")
    a.axhspan(0.15, 0.19, color=GREEN, alpha=0.2, label="FE rebound band ≈ 0.17 (paper)")
    a.axvline(cal["value_n_per_m"], color=GREEN, ls="--", label=f"k2 for rebound 0.17: {cal['value_n_per_m']:.0f} N/m")
    a.axvline(2e3, color="0.4", ls=":", label="paper's k_cone = 2 kN/m")
    a.set_xlabel("lateral contact stiffness k2 (N/m)")
    a.set_ylabel("on-resonance rebound |z(L)|/max|z|")
    a.set_title("(a) rebound vs lateral stiffness (rigid tip, m3)")
    a.legend(fontsize=7)
    ks = np.geomspace(1e3, 1e7, 30)
    series = _sweep(probe, "cone-scalar", (1e3, 1e7), 30)
    rigid = _sweep(probe, "rigid", (1e3, 1e7), 30)
    for ds, lab in ((series, "k2 = (1/k* + 1/k_cone)⁻¹"), (rigid, "k2 = k* (rigid, unphysical)")):
        ok = (ds.d_ns_kind.values == "interior") & (ds.d_esbs_kind.values == "interior")
        b.semilogx(ds.k1.values, np.where(ok, ds.d_ns_from_end_um - ds.d_esbs_from_end_um, np.nan), label=lab)
    b.set_xlabel("k* (N/m)")
    b.set_ylabel("D-NS − D-ESBS (µm)")
    b.set_title("(b) separation vs contact stiffness")
    b.legend(fontsize=7)
    suptitle(fig, "Fig. S10 reconciliation with the FE rebound", "k1 = k*; lateral spring as labelled")
    ds = xr.Dataset({"rebound_k5": ("k2", curves[0].rebound.values), "rebound_k6": ("k2", curves[1].rebound.values)},
                    coords={"k2": ("k2", k2, {"units": "N/m"})},
                    attrs={"figure": "figS10", "k2_for_rebound_0p17": cal["value_n_per_m"], "k_star_sweep": list(ks)})
    return fig, ds
