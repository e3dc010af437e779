"""Overhang-treatment and model-benchmark figures: Figs. S2, S13, S14, S15, S16."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..drive import Drive
from ..nulls import operating_points
from ..response import solve
from ..studies.benchmark import fold_study, four_model_benchmark
from .common import GREEN, mark_contact, multi75, new, suptitle

MODEL_STYLE = {"m1": dict(color="0.35"), "m2": dict(color="tab:blue", ls="--"), "m3": dict(color="tab:orange"),
               "m4": dict(color="tab:green")}


def figS2():
    probe = multi75()
    c = Contact(normal_stiffness=1e4)
    x = np.linspace(0, probe.length, 1201)
    xl = x / probe.length
    shapes, fcr = {}, {}
    for m in ("m2", "m3"):
        fcr[m] = operating_points(probe, c, m).resonance.frequency
        z = np.abs(solve(probe, c, Drive.piezo(), [fcr[m]], x, m, orders=(0,)).z.values[0])
        shapes[m] = z / z.max()
    f = np.linspace(0.994, 1.008, 1401) * fcr["m3"]
    spec = {m: np.abs(solve(probe, c, Drive.piezo(), f, [0.53 * probe.length], m, orders=(0,)).z.values[:, 0])
            for m in ("m2", "m3")}
    fig, (a, b, s) = new(1, 3, figsize=(12, 3.6))
    for m, lab in (("m2", "terminal BC + cubic extrapolation (m2)"), ("m3", "two-segment (m3)")):
        a.plot(xl, shapes[m], label=lab, **MODEL_STYLE[m])
        s.plot(f / 1e3, spec[m] * 1e12, label=f"{lab}: f_CR = {fcr[m] / 1e3:.3f} kHz", **MODEL_STYLE[m])
    a.axvspan(0.9, 1.0, color="0.9", zorder=0)
    a.set_xlabel("x/L")
    a.set_ylabel("|z| / max")
    a.set_title("(a) on-resonance mode shape")
    a.legend(fontsize=7)
    resid = 100 * (shapes["m2"] - shapes["m3"])
    b.plot(xl, resid, color="k")
    b.axvspan(0.9, 1.0, color="0.9", zorder=0)
    b.set_xlabel("x/L")
    b.set_ylabel("residual m2 − m3 (% of peak)")
    b.set_title(f"(b) max {np.abs(resid[xl < 0.9]).max():.3f} % for x/L < 0.9, {np.abs(resid).max():.2f} % overall")
    s.set_xlabel("frequency (kHz)")
    s.set_ylabel("|z(0.53 L)| (pm), d1 = 3 pm")
    s.set_title(f"(c) mid-lever spectra: Δf_CR = {fcr['m2'] - fcr['m3']:.0f} Hz")
    s.legend(fontsize=7)
    suptitle(fig, "Fig. S2 two-segment solution vs terminal BC + cubic extrapolation (Multi75E-G)",
             "frictionless k2 = 0, k* = 1e4 N/m, rigid tip")
    ds = xr.Dataset({"shape_m2": ("x", shapes["m2"]), "shape_m3": ("x", shapes["m3"]),
                     "spectrum_m2": ("frequency", spec["m2"]), "spectrum_m3": ("frequency", spec["m3"])},
                    coords={"x": ("x", x, {"units": "m"}), "frequency": ("frequency", f, {"units": "Hz"})},
                    attrs={"figure": "figS2", "f_cr_m2_hz": fcr["m2"], "f_cr_m3_hz": fcr["m3"]})
    return fig, ds


def figS13():
    probe = multi75()
    ds = fold_study(probe)
    fig, ax = new(figsize=(7, 4.2))
    colors = {"m2/rigid": "0.45", "m2/cone": "tab:blue", "m3/rigid": "tab:orange", "m3/cone": "tab:green"}
    for comb in ds.combination.values:
        d = ds.sel(combination=comb)
        ax.semilogx(ds.k1, d.d_ns_from_end_um, color=colors[str(comb)], label=str(comb))
        ax.semilogx(ds.k1, d.secondary_node_from_end_um, "x", color=colors[str(comb)], ms=6)
    ax.axhline(probe.tip_setback * 1e6, color="0.4", ls=":", label="contact")
    ax.set_xlabel("k1 (N/m)")
    ax.set_ylabel("D-NS, distance from the free end (µm)")
    ax.legend(title="overhang / contact  (× spurious second node)", fontsize=7)
    suptitle(fig, "Fig. S13 decomposition of the spurious D-NS fold (tall tip H = 15 µm)",
             "k2 = 0.85 k1; rigid tip or elastic cone k_cone = 2 kN/m (full 2×2)")
    return fig, ds.assign_attrs(figure="figS13")


def figS14():
    probe = multi75()
    c = Contact(normal_stiffness=7.1e3, lateral_ratio=0.85)
    x = np.linspace(0.85, 1.0, 601) * probe.length
    fig, (a, b) = new(1, 2, figsize=(11, 3.8))
    prof = {}
    for m in ("m2", "m3"):
        f = operating_points(probe, c, m).resonance.frequency
        full = np.abs(solve(probe, c, Drive.piezo(), [f], None, m, orders=(0,)).z.values[0]).max()
        prof[m] = np.abs(solve(probe, c, Drive.piezo(), [f], x, m, orders=(0,)).z.values[0]) / full
        a.plot(x / probe.length, prof[m], label={"m2": "previous: terminal BC + cubic", "m3": "two-segment"}[m],
               **MODEL_STYLE[m])
    mark_contact(a, probe.contact_position / probe.length)
    a.set_xlabel("x/L")
    a.set_ylabel("|z| / max")
    a.set_title("(a) on-resonance near-tip profile, k1 = 7.1 kN/m")
    a.legend(fontsize=7)
    bench = four_model_benchmark(probe, np.geomspace(1e2, 1e9, 57))
    for m in ("m2", "m3"):
        d = bench.sel(model=m, ratio=0.85)
        inner = d.d_ns_kind.values == "interior"
        b.semilogx(bench.k1, np.where(inner, d.d_ns_from_end_um, np.nan), label=m, **MODEL_STYLE[m])
        b.semilogx(bench.k1.values[~inner], d.d_ns_from_end_um.values[~inner], "x", color=MODEL_STYLE[m]["color"])
    b.axhline(probe.tip_setback * 1e6, color="0.4", ls=":", label="contact")
    b.set_xlabel("k1 (N/m)")
    b.set_ylabel("D-NS from the free end (µm)")
    b.set_title("(b) D-NS branch: previous (fold) vs corrected")
    b.legend(fontsize=7)
    suptitle(fig, "Fig. S14 (beam parts) previous vs corrected two-segment solution",
             "k2 = 0.85 k1, rigid tip, zero-damping branch from the m2/m3 benchmark")
    ds = xr.Dataset({"profile_m2": ("x", prof["m2"]), "profile_m3": ("x", prof["m3"])},
                    coords={"x": ("x", x, {"units": "m"})}, attrs={"figure": "figS14"})
    return fig, ds


def figS15():
    # FE geometry of the paper: L = 240 µm with the contact at x/L = 0.955
    probe = multi75().replace(length=240e-6, tip_setback=0.045 * 240e-6, name="multi75e-g FE geometry")
    ks = (1e3, 1e4, 1e5, 1e6)
    fig, axes = new(2, 4, figsize=(12, 5.2))
    x = np.linspace(0, probe.length, 801)
    xl = x / probe.length
    out = {}
    for col, k in enumerate(ks):
        for m, tip, lab in (("m4", "cone-full", "two-segment, elastic tip"), ("m2", "cone-full", "cubic extrapolation, same contact")):
            c = Contact.isotropic(k, tip_model=tip)
            f = operating_points(probe, c, m).resonance.frequency
            z = np.abs(solve(probe, c, Drive.piezo(), [f], x, m, orders=(0,)).z.values[0])
            z /= z.max()
            out[f"{m}_{k:g}"] = z
            style = dict(color="tab:orange") if m == "m4" else dict(color="tab:blue", ls="--")
            for row in (0, 1):
                axes[row, col].plot(xl, z, label=lab, **style)
        for row in (0, 1):
            mark_contact(axes[row, col], probe.contact_position / probe.length)
        axes[0, col].set_title(f"k* = {k:g} N/m")
        axes[1, col].set_xlim(0.85, 1.0)
        axes[1, col].set_ylim(0, 0.4)
        axes[1, col].set_xlabel("x/L (near-tip zoom)")
    axes[0, 0].set_ylabel("|z| / max (full lever)")
    axes[1, 0].set_ylabel("|z| / max (near tip)")
    axes[0, 0].legend(fontsize=7)
    suptitle(fig, "Fig. S15 (beam parts) on-resonance shapes on the FE geometry (L = 240 µm, contact at x/L = 0.955)",
             "elastic-tip contact k1 = k2 = k* through k_cone = 2 kN/m for both overhang treatments")
    ds = xr.Dataset({k: ("x", v) for k, v in out.items()}, coords={"x": ("x", x, {"units": "m"})},
                    attrs={"figure": "figS15", "length_um": 240.0, "contact_x_over_l": 0.955})
    return fig, ds


def figS16():
    probe = multi75()
    ds = four_model_benchmark(probe, np.geomspace(1e2, 1e9, 57))
    fig, axes = new(2, 2, figsize=(11, 7.5))
    a, b, c, d = axes.ravel()
    a.axis("off")
    rows = [("m1", "Bradler, tip at the free end", "f1(k1), slope null", "no interior D-NS"),
            ("m2", "m1 + cubic extrapolation", "f1 = m3 to < 0.01 %", "spurious overhang node, z''(L) ≠ 0"),
            ("m3", "two segments, true free end", "D-NS birth and plateau", "expelled at k1 ≳ 5e7 (rigid lock)"),
            ("m4", "m3 + compliant cone", "null held at the contact", "cannot give FE separation")]
    a.set_title("(a) models: what each captures (green) and misses (red)")
    for i, (m, what, good, bad) in enumerate(rows):
        y = 0.85 - 0.22 * i
        a.text(0.0, y, m.upper(), fontsize=11, weight="bold", transform=a.transAxes)
        a.text(0.1, y, what, transform=a.transAxes)
        a.text(0.1, y - 0.08, "✓ " + good, color=GREEN, transform=a.transAxes)
        a.text(0.55, y - 0.08, "✗ " + bad, color="tab:red", transform=a.transAxes)
    for m in ("m1", "m2", "m3", "m4"):
        sel = ds.sel(model=m, ratio=0.85)
        b.semilogx(ds.k1, sel.f_cr_hz / 1e3, label=m, **MODEL_STYLE[m])
        inner = sel.d_ns_kind.values == "interior"
        c.semilogx(ds.k1, np.where(inner, sel.d_ns_from_end_um, np.nan), label=m, **MODEL_STYLE[m])
        c.semilogx(ds.k1.values[~inner], sel.d_ns_from_end_um.values[~inner], "x", color=MODEL_STYLE[m]["color"], ms=4)
        d.plot(ds.x.values / probe.length, ds.near_tip_shape.sel(model=m), label=m, **MODEL_STYLE[m])
    if "k1_fine" in ds:
        c.semilogx(ds.k1_fine, ds.m3_fine_d_ns_from_end_um, color="tab:blue", lw=0.8, label="m3 fine grid (46 pts)")
    b.set_xlabel("k1 (N/m)")
    b.set_ylabel("first contact resonance (kHz)")
    b.set_title("(b) resonance, k2/k1 = 0.85")
    b.legend()
    c.axhline(probe.tip_setback * 1e6, color="0.4", ls=":", label="contact (10.9 µm)")
    c.set_xlabel("k1 (N/m)")
    c.set_ylabel("D-NS from the free end (µm)")
    c.set_title("(c) displacement-null branches (× boundary minima)")
    c.legend(fontsize=7)
    mark_contact(d, probe.contact_position / probe.length)
    d.set_xlabel("x/L")
    d.set_ylabel("|z| / max")
    d.set_title("(d) near-tip mode shape at k1 = 1e6 N/m")
    d.legend()
    suptitle(fig, "Fig. S16 four-model benchmark (Multi75E-G, piezo drive, zero contact damping)",
             "k2 = 0.85 k1; m4: k_cone = 2 kN/m (full 2×2)")
    return fig, ds.assign_attrs(figure="figS16")
