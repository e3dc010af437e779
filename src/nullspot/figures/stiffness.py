"""Stiffness-dependence figures: Fig. 2A–C, S9, S10."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..studies.calibration import calibrate_cone, rebound_curve
from ..studies.maps import frequency_position_map, normalized_profiles
from ..nulls import operating_points_batch, separation_um
from ..solver import BeamModel
from ..studies.sweeps import SweepSpec, stiffness_sweep
from .common import (ELASTIC_LABEL, GREEN, PAPER_K_CONE, PAPER_REBOUND, PAPER_SEPARATION_UM, attr, branch, caption,
                     elastic, finish, mark_contact, multi75, new, paper_band, suptitle)

K_FIG2 = (1e2, 1e3, 1e4, 1e6)
MAPS = (("slope_amplitude", "x", "slope amplitude, full lever", True),
        ("slope_phase", "x", "slope phase, full lever", False),
        ("z_zoom_amplitude", "x_zoom", "displacement amplitude, near tip", True),
        ("z_zoom_phase", "x_zoom", "displacement phase, near tip", False))


def sweep(probe, tip, k_range=(1e2, 1e6), n=50, ratio=1.0, kcone=2e3):
    """The elastic-tip (k2 = ``ratio``·k1) stiffness sweep the figures use (m4; m3 for a rigid tip)."""
    spec = SweepSpec(probe, Contact(normal_stiffness=1.0, tip_model=tip, cone_lateral_stiffness=kcone),
                     "m4" if tip != "rigid" else "m3", k2_ratio=ratio)
    return stiffness_sweep(spec, np.geomspace(*k_range, n), workers=1, chunk_size=n)  # one batch


def prefixed(ds: xr.Dataset, prefix: str) -> xr.Dataset:
    """A sweep's variables as ``PREFIX_NAME`` on its own dim ``k1_PREFIX`` (several sweeps in one file)."""
    dim = f"k1_{prefix}"
    out = ds.rename({"k1": dim}).rename({v: f"{prefix}_{v}" for v in ds.data_vars})
    out[dim].attrs["long_name"] = f"normal contact stiffness ({prefix} sweep)"
    for key in ("transitions", "tip_model", "model", "k2_ratio"):
        if key in ds.attrs:
            out.attrs[f"{prefix}_{key}"] = ds.attrs[key]
    return out


def merged_sweeps(sweeps: dict[str, xr.Dataset]) -> xr.Dataset:
    """Several sweeps in one Dataset (:func:`prefixed`), each with its signed separation ``NAME_separation_um``."""
    out = xr.merge([prefixed(ds, name) for name, ds in sweeps.items()], combine_attrs="drop_conflicts")
    for name, ds in sweeps.items():
        out[f"{name}_separation_um"] = (f"k1_{name}", separation_um(ds.d_ns_from_end_um, ds.d_ns_kind,
                                                                  ds.d_esbs_from_end_um, ds.d_esbs_kind),
                                        {"units": "um", "long_name": "D-NS − D-ESBS, NaN unless both interior"})
    return out


def data_fig2a() -> xr.Dataset:
    probe = multi75()
    parts = []
    ks = np.array(K_FIG2)
    ops = operating_points_batch(BeamModel(probe, elastic(1.0), "m4", normal_stiffness=ks, lateral_stiffness=ks))
    for k, o in zip(K_FIG2, ops):
        ds = frequency_position_map(probe, elastic(k), "m4", n_frequencies=241, n_positions=300, ops=o)
        keep = ds[[m[0] for m in MAPS]].drop_vars("frequency").rename({"frequency": "frequency_index"})
        keep["frequency"] = ("frequency_index", ds.frequency.values, {"units": "Hz", "long_name": "drive frequency"})
        for key in ("f_cr_hz", "s_ns_x_over_l", "d_ns_x_over_l"):
            keep[key] = ((), ds.attrs[key], {"units": "Hz" if key == "f_cr_hz" else "1"})
        parts.append(keep.expand_dims(k_star=[k]))
        attrs = ds.attrs
    out = xr.concat(parts, "k_star", combine_attrs="override").set_coords("frequency")
    out.attrs = {}
    out.k_star.attrs["units"] = "N/m"
    keep_attrs = {k: v for k, v in attrs.items() if k.startswith(("probe_", "drive_")) or k in ("model", "tip_model")}
    return finish(out, "fig2a", {"row": "one contact stiffness k* per row (k_star)",
                                 "columns": "slope amplitude/phase over the lever, displacement amplitude/phase near the tip"},
                  contact=ELASTIC_LABEL, contact_x_over_l=attrs["contact_x_over_l"], **keep_attrs)


def draw_fig2a(ds: xr.Dataset):
    fig, axes = new(4, 4, figsize=(12, 11))
    xc = attr(ds, "contact_x_over_l")
    L = attr(ds, "probe_length")
    for row, k in enumerate(ds.k_star.values):
        d = ds.isel(k_star=row)
        f = d.frequency.values / 1e3
        fcr = float(d.f_cr_hz) / 1e3
        for col, (var, xdim, title, log) in enumerate(MAPS):
            ax = axes[row, col]
            v = d[var].values
            xx = d[xdim].values / L
            img = np.log10(np.maximum(v / v.max(), 1e-5)) if log else v
            dx, df = (xx[1] - xx[0]) / 2, (f[1] - f[0]) / 2
            im = ax.imshow(img, origin="lower", aspect="auto", interpolation="nearest",
                           extent=(xx[0] - dx, xx[-1] + dx, f[0] - df, f[-1] + df), cmap="viridis" if log else "twilight",
                           vmin=-5 if log else -180, vmax=0 if log else 180)
            if row == len(ds.k_star) - 1:
                fig.colorbar(im, ax=axes[:, col], location="bottom", pad=0.01, shrink=0.9, aspect=30,
                             label="log10 (amplitude / its maximum)" if log else "phase (deg)")
            ax.axhline(fcr, color="w", ls=":", lw=1)
            ax.axvline(xc, color="w", ls=":", lw=1)
            s_ns, d_ns = float(d.s_ns_x_over_l), float(d.d_ns_x_over_l)
            if col < 2 and np.isfinite(s_ns):
                ax.plot(s_ns, fcr, "o", color=GREEN, mec="w", ms=7, label="S-NS")
            if col >= 2 and np.isfinite(d_ns):
                ax.plot(d_ns, fcr, "D", color=GREEN, mec="w", ms=7, label="D-NS")
            if row == 0:
                ax.set_title(title)
            if row == len(ds.k_star) - 1:
                ax.set_xlabel("x/L")
            if col == 0:
                ax.set_ylabel(f"k* = {k:g} N/m\ndrive frequency (kHz)")
            # a row shares its frequencies, a column its positions: tick labels on the outer panels only
            ax.label_outer(remove_inner_ticks=False)
    suptitle(fig, "Fig. 2A frequency–position maps (piezo drive d1 = 3 pm; dotted: f_CR and tip; ● S-NS, ◆ D-NS)",
             str(ds.attrs["contact"]))
    return fig


def data_fig2b() -> xr.Dataset:
    ds = normalized_profiles(multi75(), list(K_FIG2), "m4", Contact.isotropic(1.0, tip_model="cone-full"))
    return finish(ds, "fig2b", {"k_star": "one panel per k*: |z|/max on resonance (piezo) and at 30 kHz (body ES)"},
                  contact=ELASTIC_LABEL)


def draw_fig2b(ds: xr.Dataset):
    fig, axes = new(1, ds.sizes["k_star"], figsize=(12, 3.4), sharey=True)
    xl = ds.x_over_l.values
    for ax, k in zip(axes, ds.k_star.values):
        d = ds.sel(k_star=k)
        mark_contact(ax, attr(ds, "contact_x_over_l"))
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
    suptitle(fig, "Fig. 2B normalised displacement profiles near the tip", str(ds.attrs["contact"]))
    return fig


def data_fig2c() -> xr.Dataset:
    probe = multi75()
    return finish(sweep(probe, "cone-full"), "fig2c", {"a": "D-NS (resonant) and D-ESBS (30 kHz) versus k*"},
                  contact=ELASTIC_LABEL, contact_from_end_um=probe.tip_setback * 1e6)


def draw_fig2c(ds: xr.Dataset):
    fig, ax = new(figsize=(6, 4))
    branch(ax, ds.k1, ds.d_ns_from_end_um, ds.d_ns_kind, marker="o", ms=6, color="tab:red", label="D-NS (resonant)")
    branch(ax, ds.k1, ds.d_esbs_from_end_um, ds.d_esbs_kind, marker="x", ms=4, color="tab:blue", label="D-ESBS (30 kHz)")
    ax.axhline(attr(ds, "contact_from_end_um"), color="0.4", ls=":", label="contact (tip) position")
    ax.set_xlabel("contact stiffness k* (N/m)")
    ax.set_ylabel("distance from the free end (µm)")
    ax.legend(title="○ D-NS, × D-ESBS: boundary minimum (no interior point)", title_fontsize=7)
    suptitle(fig, "Fig. 2C migration of D-NS and D-ESBS", str(ds.attrs["contact"]))
    return fig


def data_figS9() -> xr.Dataset:
    probe = multi75()
    full = sweep(probe, "cone-full", (1e2, 1e7), 45)
    scal = sweep(probe, "cone-scalar", (1e2, 1e7), 45)
    out = merged_sweeps({"full": full, "scalar": scal})
    return finish(out, "figS9", {"a": "D-NS and D-ESBS vs k*, full 2×2 cone (solid) and scalar k2,eff (dashed)",
                                 "b": "signed separation D-NS − D-ESBS vs k* with the paper's FE band",
                                 "c": "on-resonance rebound |z(L)|/max vs k* with the paper's FE band"},
                  contact_from_end_um=probe.tip_setback * 1e6, paper_separation_um=list(PAPER_SEPARATION_UM),
                  paper_rebound=list(PAPER_REBOUND))


def draw_figS9(ds: xr.Dataset):
    fig, (a, b, c) = new(1, 3, figsize=(14, 4.2))
    for name, ls, lab in (("full", "-", "full 2×2 cone"), ("scalar", "--", "scalar k2,eff")):
        k = ds[f"k1_{name}"].values
        branch(a, k, ds[f"{name}_d_ns_from_end_um"], ds[f"{name}_d_ns_kind"], marker="o", ms=5, color="tab:red",
               ls=ls, label=f"D-NS, {lab}")
        branch(a, k, ds[f"{name}_d_esbs_from_end_um"], ds[f"{name}_d_esbs_kind"], color="tab:blue", ls=ls,
               label=f"D-ESBS, {lab}")
        b.semilogx(k, ds[f"{name}_separation_um"].values, ls=ls, color="k", label=lab)
        c.semilogx(k, ds[f"{name}_rebound"].values, ls=ls, color=GREEN, label=lab)
    a.axhline(attr(ds, "contact_from_end_um"), color="0.4", ls=":", label="contact")
    a.set_xlabel("k* (N/m)")
    a.set_ylabel("distance from the free end (µm)")
    a.legend(fontsize=7, title="○/× boundary minimum", title_fontsize=7)
    a.set_title("(a) D-NS and D-ESBS")
    paper_band(b, ds.attrs["paper_separation_um"], "separation", "tab:blue")
    b.axhline(0, color="0.6", lw=0.7)
    b.set_xlabel("k* (N/m)")
    b.set_ylabel("D-NS − D-ESBS (µm; > 0: D-ESBS nearer the free end)")
    b.set_title("(b) signed separation")
    b.legend(fontsize=7)
    paper_band(c, ds.attrs["paper_rebound"], "rebound", GREEN)
    c.set_xlabel("k* (N/m)")
    c.set_ylabel("on-resonance rebound |z(L)|/max|z|")
    c.set_title("(c) overhang rebound")
    c.legend(fontsize=7)
    suptitle(fig, "Fig. S9 explicit elastic tip vs scalar compliance-limited spring",
             "k1 = k2 = k*, k_cone = 2 kN/m, m4")
    return fig


def data_figS10() -> xr.Dataset:
    probe = multi75()
    k2 = np.geomspace(30, 1e5, 30)
    curves = {ks: rebound_curve(probe, ks, k2, "k2") for ks in (1e5, 1e6)}
    scalar = calibrate_cone(probe, 0.17, 1e5, "k2")
    cone = calibrate_cone(probe, 0.17, 1e5, "kcone")
    series = sweep(probe, "cone-scalar", (1e3, 1e7), 30)
    rigid = sweep(probe, "rigid", (1e3, 1e7), 30)
    out = merged_sweeps({"series": series, "rigid": rigid})
    for ks, c in curves.items():
        out[f"rebound_k{int(np.log10(ks))}"] = ("k2", c.rebound.values, {
            "units": "1", "long_name": f"on-resonance rebound |z(L)|/max at k* = {ks:g} N/m (rigid tip, m3)"})
    out = out.assign_coords(k2=("k2", k2, {"units": "N/m", "long_name": "lateral contact stiffness"}))
    return finish(out, "figS10", {"a": "rebound vs lateral stiffness k2 at k* = 1e5 and 1e6 N/m, FE band and k2 for 0.17",
                                  "b": "D-NS − D-ESBS vs k*: series k2 = (1/k* + 1/k_cone)^-1 and rigid k2 = k*, FE band"},
                  k2_for_rebound_0p17_n_per_m=scalar["value_n_per_m"], kcone_for_rebound_0p17_n_per_m=cone["value_n_per_m"],
                  paper_k_cone_n_per_m=PAPER_K_CONE, paper_rebound=list(PAPER_REBOUND),
                  paper_separation_um=list(PAPER_SEPARATION_UM))


def draw_figS10(ds: xr.Dataset):
    fig, (a, b) = new(1, 2, figsize=(11, 4.4))
    k2 = ds.k2.values
    for var, ls, lab in (("rebound_k5", "-", "k* = 1e+05 N/m"), ("rebound_k6", "--", "k* = 1e+06 N/m")):
        a.semilogx(k2, ds[var].values, ls=ls, label=lab)
    paper_band(a, ds.attrs["paper_rebound"], "rebound", GREEN)
    k2_cal, kc_cal, k_paper = (attr(ds, k) for k in ("k2_for_rebound_0p17_n_per_m", "kcone_for_rebound_0p17_n_per_m",
                                                      "paper_k_cone_n_per_m"))
    a.axvline(k2_cal, color=GREEN, ls="--", label=f"k2 for rebound 0.17 (here): {k2_cal:.0f} N/m")
    a.axvline(k_paper, color="0.4", ls=":", label=f"paper: k_cone ≈ {k_paper / 1e3:g} kN/m")
    a.set_xlabel("lateral contact stiffness k2 (N/m)")
    a.set_ylabel("on-resonance rebound |z(L)|/max|z|")
    a.set_title("(a) rebound vs lateral stiffness (rigid tip, m3)")
    a.legend(fontsize=7)
    paper_band(b, ds.attrs["paper_separation_um"], "separation", "tab:blue")
    for name, lab in (("series", "k2 = (1/k* + 1/k_cone)⁻¹"), ("rigid", "k2 = k* (rigid, unphysical)")):
        b.semilogx(ds[f"k1_{name}"].values, ds[f"{name}_separation_um"].values, label=lab)
    b.set_xlabel("k* (N/m)")
    b.set_ylabel("D-NS − D-ESBS (µm)")
    b.set_title("(b) separation vs contact stiffness")
    b.legend(fontsize=7)
    suptitle(fig, "Fig. S10 reconciliation with the FE rebound", "k1 = k*; lateral spring as labelled")
    caption(fig, f"Disagreement with the paper: it reads k_cone ≈ {k_paper / 1e3:g} kN/m off the FE rebound ≈ 0.17; "
                 f"in this beam model rebound 0.17 needs k2 = {k2_cal / 1e3:.2f} kN/m (scalar spring, m3) or "
                 f"k_cone = {kc_cal / 1e3:.2f} kN/m (explicit cone, m4) at k* = 1e5 N/m.\n"
                 f"The figures keep the paper's {k_paper / 1e3:g} kN/m as the m4 default and show both.")
    return fig
