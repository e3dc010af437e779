"""DC ramp (Fig. S3), probe design (Fig. S11) and rebound/separation trade-off (Fig. S17)."""

from __future__ import annotations

import matplotlib
import numpy as np
import xarray as xr

from ..studies.calibration import rebound_curve
from ..studies.dc_ramp import dc_ramp
from ..studies.design import design_study
from ..studies.sweeps import transitions_of
from .common import (ELASTIC_LABEL, GREEN, ORANGE, PAPER_DESBS_ONSET, PAPER_REBOUND, PAPER_SEPARATION_UM, attr, branch,
                     elastic, finish, mark_contact, multi75, new, paper_band, suptitle)
from .stiffness import prefixed, sweep

S11_AXES = (("tip_height", 1e6, "tip height H (µm)"), ("tilt", 180 / np.pi, "tilt φ (deg)"),
            ("tip_setback", 1e6, "overhang Δx (µm)"))


def _onset(ds: xr.Dataset, point: str) -> float:
    """k1 where ``point`` becomes interior (the sweep's located "born" transition), NaN if none."""
    born = [t["k1"] for t in transitions_of(ds) if t["point"] == point and t["event"] == "born"]
    return float(born[0]) if born else float("nan")


def data_figS3() -> xr.Dataset:
    probe = multi75()
    ramp = dc_ramp(probe, elastic(5e3), "m4")
    sw = sweep(probe, "cone-full", (1e2, 1e6), 40)
    out = xr.merge([ramp, prefixed(sw, "sweep")], combine_attrs="override")
    return finish(out, "figS3", {"a": "|z| profiles at 30 kHz for V_DC − V_CPD = −6…+6 V at k1 = 5 kN/m; pinch = D-ESBS",
                                 "b": "D-ESBS and D-NS vs k1; shaded: the D-ESBS runs off the free end"},
                  contact=ELASTIC_LABEL, contact_from_end_um=probe.tip_setback * 1e6, ramp_k1=5e3,
                  desbs_onset_n_per_m=_onset(sw, "d_esbs"), paper_desbs_onset_n_per_m=PAPER_DESBS_ONSET)


def draw_figS3(ds: xr.Dataset):
    fig, (a, b) = new(1, 2, figsize=(11.5, 4.2))
    xl = ds.x_over_l.values
    bias = ds.bias.values
    cmap = matplotlib.colormaps["coolwarm"]
    norm = matplotlib.colors.Normalize(bias.min(), bias.max())
    for i, v in enumerate(bias):
        a.plot(xl, ds.z_amplitude.values[i] * 1e12, color=cmap(norm(v)), lw=1)
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=a, label="V_DC − V_CPD (V)", pad=0.01)
    mark_contact(a, attr(ds, "contact_x_over_l"), overhang=False)
    a.axvline(attr(ds, "pinch_x_over_l"), color=GREEN, lw=1.5, label=f"DC pinch ({attr(ds, 'pinch_from_end_um'):.2f} µm from end)")
    a.axvline(attr(ds, "d_esbs_x_over_l"), color="k", ls="--", lw=0.8, label=f"direct D-ESBS ({attr(ds, 'd_esbs_from_end_um'):.2f} µm)")
    a.axvline(attr(ds, "d_ns_x_over_l"), color=ORANGE, ls="--", label=f"D-NS ({attr(ds, 'd_ns_from_end_um'):.2f} µm)")
    a.set_xlim(0.9, 1.0)
    a.set_ylim(0, None)
    a.set_xlabel("x/L")
    a.set_ylabel("|z| at 30 kHz (pm)")
    a.set_title(f"(a) profiles for V_DC − V_CPD = {bias.min():g}…{bias.max():+g} V, k1 = {attr(ds, 'ramp_k1') / 1e3:g} kN/m")
    a.legend(fontsize=7)
    k = ds.k1_sweep.values
    onset, paper = attr(ds, "desbs_onset_n_per_m"), attr(ds, "paper_desbs_onset_n_per_m")
    if np.isfinite(onset):
        b.axvspan(k.min(), onset, color="0.88", zorder=0, label=f"D-ESBS runs off the free end (k1 < {onset / 1e3:.2f} kN/m)")
    b.axvline(paper, color="0.2", ls="-.", lw=1, label=f"paper: onset ≈ {paper / 1e3:g} kN/m")
    branch(b, k, ds.sweep_d_esbs_from_end_um, ds.sweep_d_esbs_kind, color="k", label="D-ESBS")
    branch(b, k, ds.sweep_d_ns_from_end_um, ds.sweep_d_ns_kind, marker="o", ms=5, color=ORANGE, label="D-NS")
    b.axhline(attr(ds, "contact_from_end_um"), color="0.4", ls=":", label="contact")
    b.axvline(attr(ds, "ramp_k1"), color="0.6", lw=0.8)
    b.set_xlim(k.min(), k.max())
    b.set_xlabel("k1 (N/m)")
    b.set_ylabel("distance from the free end (µm)")
    b.set_title("(b) D-ESBS and D-NS vs k1 (× / ○ no interior point; grey line: k1 of (a))")
    b.legend(fontsize=7)
    suptitle(fig, "Fig. S3 locating the D-ESBS by DC-bias ramp (piezo d1 = 3 pm + body ES, V_AC = 1 V)",
             str(ds.attrs["contact"]))
    return fig


def data_figS11() -> xr.Dataset:
    base = multi75()
    grids = {"tip_height": np.linspace(2e-6, 50e-6, 25), "tilt": np.radians(np.linspace(0, 20, 21)),
             "tip_setback": np.linspace(0.5e-6, 25e-6, 25)}
    parts = {name: design_study(base, {name: v}, elastic(1e4), "m4", workers=1) for name, v in grids.items()}
    out = xr.merge([d.rename({k: f"{n}_{k}" for k in d.data_vars}) for n, d in parts.items()], combine_attrs="drop_conflicts")
    return finish(out, "figS11", {name: f"top: D-NS, D-ESBS, contact vs {label}; bottom: |D-NS − D-ESBS|"
                                  for name, _, label in S11_AXES},
                  contact=ELASTIC_LABEL, k_star=1e4, **{f"base_{n}": getattr(base, n) for n in grids})


def draw_figS11(ds: xr.Dataset):
    fig, axes = new(2, 3, figsize=(12, 6))
    for col, (name, scale, label) in enumerate(S11_AXES):
        v = ds[name].values * scale
        top, bot = axes[0, col], axes[1, col]
        kind = ds[f"{name}_d_esbs_kind"].values.astype(str)
        inner = kind == "interior"
        top.plot(v, ds[f"{name}_d_ns_from_end_um"], color="tab:red", label="D-NS")
        top.plot(v, np.where(inner, ds[f"{name}_d_esbs_from_end_um"], np.nan), color="tab:blue", label="D-ESBS")
        top.plot(v[~inner], ds[f"{name}_d_esbs_from_end_um"].values[~inner], "x", color="tab:blue",
                 label="no interior D-ESBS")
        top.plot(v, ds[f"{name}_contact_from_end_um"], color=GREEN, ls=":", label="contact / tip")
        bot.plot(v, np.abs(ds[f"{name}_separation_um"]), color="k")
        for ax in (top, bot):
            ax.axvline(attr(ds, f"base_{name}") * scale, color="0.6", lw=1)
            ax.set_xlabel(label)
        top.set_ylabel("distance from the free end (µm)")
        bot.set_ylabel("|D-NS − D-ESBS| (µm)")
        top.legend(fontsize=7)
    suptitle(fig, f"Fig. S11 probe-geometry design study at k* = {attr(ds, 'k_star') / 1e3:g} kN/m (grey: Multi75E-G base)",
             str(ds.attrs["contact"]))
    return fig


def data_figS17() -> xr.Dataset:
    probe = multi75()
    k_star = 1e5
    scalar = rebound_curve(probe, k_star, np.geomspace(30, 3e6, 30), "k2")
    cone = rebound_curve(probe, k_star, np.geomspace(30, 3e6, 30), "kcone")
    out = xr.merge([scalar.rename({v: f"scalar_{v}" for v in scalar.data_vars}),
                    cone.rename({v: f"cone_{v}" for v in cone.data_vars})], combine_attrs="drop_conflicts")
    return finish(out, "figS17", {"a": "scalar lateral spring k2 (rigid tip, m3): rebound and |D-NS − D-ESBS| vs k2",
                                  "b": "explicit cone k_cone (k1 = k2 = k*, m4): rebound and |D-NS − D-ESBS| vs k_cone"},
                  k_star=k_star, paper_rebound=list(PAPER_REBOUND), paper_separation_um=list(PAPER_SEPARATION_UM))


def draw_figS17(ds: xr.Dataset):
    fig, axes = new(1, 2, figsize=(11.5, 4.2))
    for ax, key, tag, lab in ((axes[0], "k2", "scalar", "(a) scalar lateral spring k2 (rigid tip, m3)"),
                              (axes[1], "kcone", "cone", "(b) explicit elastic cone k_cone (k1 = k2 = k*, m4)")):
        k = ds[key].values
        sep = ax.twinx()
        bands = [paper_band(ax, ds.attrs["paper_rebound"], "rebound", GREEN),
                 paper_band(sep, ds.attrs["paper_separation_um"], "separation (µm)", "tab:blue")]
        lines = [ax.semilogx(k, ds[f"{tag}_rebound"].values, "-o", ms=3, color=GREEN, label="rebound |z(L)|/max")[0],
                 sep.semilogx(k, np.abs(ds[f"{tag}_separation_um"].values), "-s", ms=3, color=ORANGE,
                              label="|D-NS − D-ESBS|")[0]]
        ax.set_xlabel(f"{'k2' if key == 'k2' else 'k_cone'} (N/m)")
        ax.set_ylabel("on-resonance rebound |z(L)|/max|z|", color=GREEN)
        sep.set_ylabel("|D-NS − D-ESBS| (µm)", color=ORANGE)
        ax.set_ylim(0, None)
        sep.set_ylim(0, None)
        ax.set_title(lab)
        ax.legend(lines + bands, [h.get_label() for h in lines + bands], fontsize=7, ncol=2, loc="upper center",
                  bbox_to_anchor=(0.5, -0.16))
    suptitle(fig, f"Fig. S17 rebound and D-NS/D-ESBS separation vs lateral stiffness at k* = {attr(ds, 'k_star'):g} N/m",
             "the FE rebound and the FE separation are reached in disjoint stiffness windows")
    return fig
