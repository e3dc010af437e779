"""Overhang-treatment and model-benchmark figures: Figs. S2, S13, S14, S15, S16."""

from __future__ import annotations

from functools import cache

import numpy as np
import xarray as xr

from ..contact import Contact
from ..drive import Drive
from ..response import solve
from ..solver import BeamModel
from ..studies.benchmark import fold_study, four_model_benchmark
from ..studies.maps import resonant_profiles
from .common import GREEN, attr, branch, finish, mark_contact, multi75, new, suptitle
from .fem import draw_fem_profile, fem_overlay

MODEL_STYLE = {"m1": dict(color="0.35"), "m2": dict(color="tab:blue", ls="--"), "m3": dict(color="tab:orange"),
               "m4": dict(color="tab:green")}
#: Boundary-minimum markers per model, distinct so that coinciding ones stay visible.
MODEL_MARKER = {"m1": "s", "m2": "o", "m3": "x", "m4": "+"}
BENCH_K1 = np.geomspace(1e2, 1e9, 57)
S15_K = (1e3, 1e4, 1e5, 1e6)


@cache
def _benchmark() -> xr.Dataset:
    """The four-model benchmark behind Figs. S14b and S16, computed once per process (callers copy it)."""
    return four_model_benchmark(multi75(), BENCH_K1, ratios=(0.85,))


def benchmark() -> xr.Dataset:
    """A copy of :func:`_benchmark` (the figures add attributes to theirs)."""
    return _benchmark().copy(deep=True)


def data_figS2() -> xr.Dataset:
    probe = multi75()
    c = Contact(normal_stiffness=1e4)
    x = np.linspace(0, probe.length, 1201)
    shapes, fcr = {}, {}
    for m in ("m2", "m3"):
        f, z = resonant_profiles(BeamModel(probe, c, m), x / probe.length)
        fcr[m] = float(f[0])
        shapes[m] = z[0] / z[0].max()
    f = np.linspace(0.994, 1.008, 1401) * fcr["m3"]
    spec = {m: np.abs(solve(probe, c, Drive.piezo(), f, [0.53 * probe.length], m, orders=(0,)).z.values[:, 0])
            for m in ("m2", "m3")}
    ds = xr.Dataset({"shape_m2": ("x", shapes["m2"], {"units": "1"}), "shape_m3": ("x", shapes["m3"], {"units": "1"}),
                     "spectrum_m2": ("frequency", spec["m2"], {"units": "m"}),
                     "spectrum_m3": ("frequency", spec["m3"], {"units": "m"})},
                    coords={"x": ("x", x, {"units": "m"}), "x_over_l": ("x", x / probe.length, {"units": "1"}),
                            "frequency": ("frequency", f, {"units": "Hz"})})
    return finish(ds, "figS2", {"a": "on-resonance |z|/max, m2 and m3", "b": "residual m2 − m3 (% of peak)",
                                "c": "|z(0.53 L)| spectra, d1 = 3 pm"},
                  f_cr_m2_hz=fcr["m2"], f_cr_m3_hz=fcr["m3"], k1=1e4)


def draw_figS2(ds: xr.Dataset):
    fig, (a, b, s) = new(1, 3, figsize=(12, 3.6))
    xl = ds.x_over_l.values
    f = ds.frequency.values
    fcr = {m: attr(ds, f"f_cr_{m}_hz") for m in ("m2", "m3")}
    for m, lab in (("m2", "terminal BC + cubic extrapolation (m2)"), ("m3", "two-segment (m3)")):
        a.plot(xl, ds[f"shape_{m}"].values, label=lab, **MODEL_STYLE[m])
        s.plot(f / 1e3, ds[f"spectrum_{m}"].values * 1e12, label=f"{lab}: f_CR = {fcr[m] / 1e3:.3f} kHz", **MODEL_STYLE[m])
    a.axvspan(0.9, 1.0, color="0.9", zorder=0)
    a.set_xlabel("x/L")
    a.set_ylabel("|z| / max")
    a.set_title("(a) on-resonance mode shape")
    a.legend(fontsize=7)
    resid = 100 * (ds.shape_m2.values - ds.shape_m3.values)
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
             f"frictionless k2 = 0, k* = {attr(ds, 'k1'):g} N/m, rigid tip")
    return fig


def data_figS13() -> xr.Dataset:
    probe = multi75()
    ds = fold_study(probe)
    return finish(ds, "figS13", {"a": "D-NS vs k1 per overhang/contact combination; × spurious second node"})


def draw_figS13(ds: xr.Dataset):
    fig, ax = new(figsize=(7, 4.2))
    colors = {"m2/rigid": "0.45", "m2/cone": "tab:blue", "m3/rigid": "tab:orange", "m3/cone": "tab:green"}
    for comb in ds.combination.values:
        d = ds.sel(combination=comb)
        ax.semilogx(ds.k1, d.d_ns_from_end_um, color=colors[str(comb)], label=str(comb))
        ax.semilogx(ds.k1, d.secondary_node_from_end_um, "x", color=colors[str(comb)], ms=6)
    ax.axhline(attr(ds, "contact_from_end_um"), color="0.4", ls=":", label="contact")
    ax.set_xlabel("k1 (N/m)")
    ax.set_ylabel("D-NS, distance from the free end (µm)")
    ax.legend(title="overhang / contact  (× spurious second node)", fontsize=7)
    suptitle(fig, f"Fig. S13 decomposition of the spurious D-NS fold (tall tip H = {attr(ds, 'tip_height_um'):g} µm)",
             f"k2 = {attr(ds, 'k2_ratio'):g} k1; rigid tip or elastic cone k_cone = {attr(ds, 'kcone') / 1e3:g} kN/m (full 2×2)")
    return fig


def data_figS14() -> xr.Dataset:
    probe = multi75()
    k1 = 7.1e3
    c = Contact(normal_stiffness=k1, lateral_ratio=0.85)
    x = np.linspace(0.85, 1.0, 601) * probe.length
    grid = np.unique(np.concatenate([np.linspace(0.0, probe.length, 601), x]))
    prof = {}
    for m in ("m2", "m3"):
        z = resonant_profiles(BeamModel(probe, c, m), grid / probe.length)[1][0]
        prof[m] = np.interp(x, grid, z) / z.max()
    bench = benchmark().sel(model=["m2", "m3"], ratio=0.85)
    ds = xr.Dataset({"profile_m2": ("x", prof["m2"], {"units": "1"}), "profile_m3": ("x", prof["m3"], {"units": "1"}),
                     "d_ns_from_end_um": bench.d_ns_from_end_um.drop_vars("ratio"),
                     "d_ns_kind": bench.d_ns_kind.drop_vars("ratio")},
                    coords={"x": ("x", x, {"units": "m"}), "x_over_l": ("x", x / probe.length, {"units": "1"})})
    ds = fem_overlay(ds, probe, [(k1, 0.85 * k1)], "figS14")
    return finish(ds, "figS14", {"a": f"on-resonance near-tip |z|/max at k1 = {k1 / 1e3:g} kN/m, k2 = 0.85 k1, with the 3-D model",
                                 "b": "D-NS vs k1 of the previous (m2) and corrected (m3) treatment"},
                  k1=k1, k2_ratio=0.85, contact_x_over_l=probe.contact_position / probe.length,
                  contact_from_end_um=probe.tip_setback * 1e6)


def draw_figS14(ds: xr.Dataset):
    fig, (a, b) = new(1, 2, figsize=(11, 3.8))
    draw_fem_profile(a, ds, 0)
    for m in ("m2", "m3"):
        a.plot(ds.x_over_l.values, ds[f"profile_{m}"].values,
               label={"m2": "previous: terminal BC + cubic", "m3": "two-segment"}[m], **MODEL_STYLE[m])
    mark_contact(a, attr(ds, "contact_x_over_l"))
    a.set_xlim(ds.x_over_l.values[0], 1.0)
    a.set_ylim(0, 1.15 * max(float(ds.profile_m2.max()), float(ds.profile_m3.max())))
    a.set_xlabel("x/L")
    a.set_ylabel("|z| / max")
    a.set_title(f"(a) on-resonance near-tip profile, k1 = {attr(ds, 'k1') / 1e3:g} kN/m")
    a.legend(fontsize=7)
    for m in ("m2", "m3"):
        d = ds.sel(model=m)
        branch(b, ds.k1, d.d_ns_from_end_um, d.d_ns_kind, label=m, marker=MODEL_MARKER[m], ms=6, **MODEL_STYLE[m])
    b.axhline(attr(ds, "contact_from_end_um"), color="0.4", ls=":", label="contact")
    b.set_xlabel("k1 (N/m)")
    b.set_ylabel("D-NS from the free end (µm)")
    b.set_title("(b) D-NS branch: previous (fold) vs corrected (markers: boundary minima)")
    b.legend(fontsize=7)
    suptitle(fig, "Fig. S14 previous vs corrected two-segment solution",
             f"k2 = {attr(ds, 'k2_ratio'):g} k1, rigid tip, zero-damping branch from the m2/m3 benchmark")
    return fig


def data_figS15() -> xr.Dataset:
    # FE geometry of the paper: L = 240 µm with the contact at x/L = 0.955
    probe = multi75().replace(length=240e-6, tip_setback=0.045 * 240e-6, name="multi75e-g FE geometry")
    x = np.linspace(0, probe.length, 801)
    out = {}
    ks = np.array(S15_K)
    for m in ("m4", "m2"):  # one batch over k* per model
        bm = BeamModel(probe, Contact.isotropic(1.0, tip_model="cone-full"), m, normal_stiffness=ks, lateral_stiffness=ks)
        z = resonant_profiles(bm, x / probe.length)[1]
        out[f"shape_{m}"] = (("k_star", "x"), z / z.max(axis=1, keepdims=True),
                             {"units": "1", "long_name": f"|z|/max at f_CR, {m}"})
    ds = xr.Dataset(out, coords={"k_star": ("k_star", list(S15_K), {"units": "N/m"}), "x": ("x", x, {"units": "m"}),
                                 "x_over_l": ("x", x / probe.length, {"units": "1"})})
    ds = fem_overlay(ds, probe, [(k, k) for k in S15_K], "figS15")
    return finish(ds, "figS15", {"top": "on-resonance |z|/max over the lever per k*", "bottom": "near-tip zoom"},
                  length_um=240.0, contact_x_over_l=probe.contact_position / probe.length)


def draw_figS15(ds: xr.Dataset):
    fig, axes = new(2, ds.sizes["k_star"], figsize=(12, 5.4))
    xl = ds.x_over_l.values
    for col, k in enumerate(ds.k_star.values):
        for row in (0, 1):
            ax = axes[row, col]
            draw_fem_profile(ax, ds, col, label=(row, col) == (0, 0))
            ax.plot(xl, ds.shape_m4.values[col], color="tab:orange", label="two-segment, elastic tip (m4)")
            ax.plot(xl, ds.shape_m2.values[col], color="tab:blue", ls="--", label="cubic extrapolation, same contact (m2)")
            mark_contact(ax, attr(ds, "contact_x_over_l"))
        axes[0, col].set_title(f"k* = {k:g} N/m")
        axes[1, col].set_xlim(0.85, 1.0)
        axes[1, col].set_ylim(0, 0.4)
        axes[1, col].set_xlabel("x/L (near-tip zoom)")
    axes[0, 0].set_ylabel("|z| / max (full lever)")
    axes[1, 0].set_ylabel("|z| / max (near tip)")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize=8)
    suptitle(fig, f"Fig. S15 on-resonance shapes on the FE geometry (L = {attr(ds, 'length_um'):g} µm, contact at "
                  f"x/L = {attr(ds, 'contact_x_over_l'):.3f}); grey: 3-D model",
             "elastic-tip contact k1 = k2 = k* through k_cone = 2 kN/m for both overhang treatments")
    return fig


def data_figS16() -> xr.Dataset:
    return finish(benchmark(), "figS16", {"a": "what each model captures and misses", "b": "f_CR vs k1, k2/k1 = 0.85",
                                 "c": "D-NS branches (× boundary minima)", "d": "near-tip mode shape at k1 = 1e6 N/m"})


def draw_figS16(ds: xr.Dataset):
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
    L = attr(ds, "probe_length")
    for m in ("m1", "m2", "m3", "m4"):
        sel = ds.sel(model=m, ratio=0.85)
        b.semilogx(ds.k1, sel.f_cr_hz / 1e3, label=m, **MODEL_STYLE[m])
        branch(c, ds.k1, sel.d_ns_from_end_um, sel.d_ns_kind, label=m, marker=MODEL_MARKER[m], ms=3 if m == "m1" else 6,
               **MODEL_STYLE[m])
        d.plot(ds.x.values / L, ds.near_tip_shape.sel(model=m), label=m, **MODEL_STYLE[m])
    if "k1_fine" in ds:
        c.semilogx(ds.k1_fine, ds.m3_fine_d_ns_from_end_um, color="tab:blue", lw=0.8, label="m3 fine grid (46 pts)")
    b.set_xlabel("k1 (N/m)")
    b.set_ylabel("first contact resonance (kHz)")
    b.set_title("(b) resonance, k2/k1 = 0.85")
    b.legend()
    c.axhline(attr(ds, "contact_from_end_um"), color="0.4", ls=":", label=f"contact ({attr(ds, 'contact_from_end_um'):.1f} µm)")
    c.set_xlabel("k1 (N/m)")
    c.set_ylabel("D-NS from the free end (µm)")
    c.set_title("(c) displacement-null branches (markers: boundary minima)")
    c.legend(fontsize=7)
    mark_contact(d, attr(ds, "contact_position_m") / L)
    d.set_xlabel("x/L")
    d.set_ylabel("|z| / max")
    d.set_title("(d) near-tip mode shape at k1 = 1e6 N/m")
    d.legend()
    suptitle(fig, "Fig. S16 four-model benchmark (Multi75E-G, piezo drive, zero contact damping)",
             f"k2 = 0.85 k1; m4: k_cone = {attr(ds, 'kcone') / 1e3:g} kN/m (full 2×2)")
    return fig
