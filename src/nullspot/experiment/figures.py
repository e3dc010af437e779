"""Figures in the look of the paper's Figs. 3b, 3d, 3e (matplotlib, Agg backend).

Imported lazily by the CLI; nothing else in the package imports matplotlib.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_contrast", "plot_load", "plot_sweep"]

_SCAN_STYLE = {"trace": ("s", "#1f77b4", "trace"), "retrace": ("^", "#ff7f0e", "retrace"),
               "average": ("D", "k", "average")}


def _save(fig, path, dpi: int) -> Path:
    """Lay out, write (atomically: :func:`nullspot.atomic.write_with`) and close ``fig``; the one
    place these figures reach the disk. A failed write is one ``--png`` error and leaves no file."""
    from ..atomic import write_with

    fig.tight_layout()
    try:
        return write_with(Path(path), lambda tmp: fig.savefig(tmp, dpi=dpi), option="--png")
    finally:
        plt.close(fig)


def _beyond_free_end(ax, free_end_um: float, distance_um: float, label: str, color: str, y: float = 0.92):
    """A zero beyond the free end is no position on the lever: the free end as a solid grey line,
    the region beyond it hatched, and an arrow at the end naming the extrapolated distance."""
    ax.axvline(free_end_um, color="0.35", lw=1.6)
    ax.axvspan(free_end_um, ax.get_xlim()[1] if ax.get_xlim()[1] > free_end_um else free_end_um + 1.0,
               color="0.85", hatch="//", alpha=0.5, lw=0)
    ax.annotate(f"{label} beyond the free end (+{distance_um:.1f} µm)", xy=(free_end_um, y),
                xycoords=("data", "axes fraction"), xytext=(-8, 0), textcoords="offset points", ha="right",
                va="center", fontsize=7, color=color, arrowprops={"arrowstyle": "->", "color": color})


def _dns_line(ax, dns):
    if dns.position_um is None:
        return
    if getattr(dns, "beyond_free_end", None):
        _beyond_free_end(ax, dns.free_end_um, dns.position_um - dns.free_end_um, "D-NS", "red")
        return
    ax.axvline(dns.position_um, color="red", ls=":", lw=2,
               label=f"D-NS {dns.position_um:.1f} µm" + ("" if dns.inside_span else " (extrap.)"))
    if dns.ci_um is not None and all(math.isfinite(v) for v in dns.ci_um):
        ax.axvspan(dns.ci_um[0], dns.ci_um[1], color="red", alpha=0.12, lw=0)


def _contrast_bars(ax, res, legend=True):
    t = res.table
    pos = t["position"].values
    step = np.min(np.diff(pos)) if pos.size > 1 else 1.0
    scans = [s for s in ("trace", "retrace") if f"contrast_{s}" in t]
    w = 0.8 * step / max(len(scans), 1)
    for i, s in enumerate(scans):
        _, c, lbl = _SCAN_STYLE[s]
        ax.bar(pos + (i - (len(scans) - 1) / 2) * w, t[f"contrast_{s}"].values, width=w, color=c,
               alpha=0.75, label=f"{lbl} contrast")
    ax.plot(pos, t["contrast_average"].values, "k-", lw=1, label="average")
    ax.axhline(0, color="0.5", lw=0.8)
    for i, (s, zc) in enumerate(res.crossings.items()):
        if zc.position is None:
            continue
        m, c, lbl = _SCAN_STYLE[s]
        if res.beyond_free_end(s)["beyond_free_end"]:
            _beyond_free_end(ax, res.free_end_um, zc.position - res.free_end_um, f"D-ESBS {lbl}",
                             c, y=0.92 - 0.08 * i)
            continue
        ls = "--" if s == "average" else ":"
        ax.axvline(zc.position, color=c if s != "average" else "k", ls=ls, lw=1.6 if s == "average" else 1.1,
                   label=f"D-ESBS {lbl} {zc.position:.1f} µm")
    ax.set_ylabel(f"domain contrast ({t.attrs.get('units', 'pm')})")
    if legend:
        ax.legend(fontsize=7, ncol=2, loc="best")


def plot_sweep(result, path, *, contrast=None, title: str | None = None) -> Path:
    """Spectrogram with resonance/antiresonance branches and the D-NS (Fig. 3b, upper), the
    signed resonant response with its fit, and (``contrast``) the domain-contrast bars with the
    D-ESBS (Fig. 3b, lower)."""
    spec, br, dns = result.spectrogram, result.branches, result.dns
    pos = spec["position"].values
    f = spec["frequency"].values / 1e3
    amp = spec["amplitude"].values
    n_rows = 3 if contrast is not None else 2
    fig, axes = plt.subplots(n_rows, 1, figsize=(7.5, 3.2 * n_rows + 0.6), sharex=True,
                             gridspec_kw={"height_ratios": [2.2] + [1] * (n_rows - 1)})
    ax = axes[0]
    # one column per measured position (gaps stay blank where positions are sparse)
    if pos.size > 1:
        d = np.diff(pos)
        w = 0.95 * d.min() if d.max() < 1.5 * d.min() else min(d.min(), (pos[-1] - pos[0]) / 15)
    else:
        w = 1.0
    fe = np.concatenate([[f[0] - (f[1] - f[0]) / 2], (f[1:] + f[:-1]) / 2, [f[-1] + (f[-1] - f[-2]) / 2]])
    with np.errstate(divide="ignore"):
        la = np.log10(np.maximum(amp, np.nanmax(amp) * 1e-4))
    vmin, vmax = np.nanpercentile(la, 1), np.nanmax(la)
    for k, p in enumerate(pos):
        im = ax.pcolormesh([p - w / 2, p + w / 2], fe, la[k][:, None], shading="flat",
                           cmap="viridis", vmin=vmin, vmax=vmax, rasterized=True)
    ax.set_facecolor("0.92")
    ax.set_xlim(pos.min() - w, pos.max() + w)
    cb = fig.colorbar(im, cax=ax.inset_axes([1.01, 0.0, 0.025, 1.0]))
    cb.set_label(f"log$_{{10}}$ amplitude ({spec['amplitude'].attrs.get('units', '')})")
    fr = br["resonance_hz"].values / 1e3
    fa = br["antiresonance_hz"].values / 1e3
    ax.plot(pos, fr, "o", mfc="none", mec="white", ms=6, label="resonance (DHO fit)")
    ax.plot(pos, fa, "x", color="#ff66cc", ms=6, mew=1.6, label="antiresonance")
    xx = np.linspace(pos.min(), pos.max(), 200)
    if dns.resonance_fit is not None:
        ax.plot(xx, dns.resonance_fit(xx) / 1e3, "w-", lw=1)
    if dns.antiresonance_fit is not None:
        yy = dns.antiresonance_fit(xx) / 1e3
        ok = (yy >= f[0]) & (yy <= f[-1])
        ax.plot(xx[ok], yy[ok], "-", color="#ff66cc", lw=1)
    _dns_line(ax, dns)
    ax.set_ylabel("frequency (kHz)")
    ax.set_ylim(f[0], f[-1])
    load = result.load_nn
    ttl = title or ("Resonance spectrogram" + (f" — {load:g} nN" if load == load else ""))
    ax.set_title(ttl)
    ax.legend(fontsize=7, loc="upper right", framealpha=0.7)
    ax2 = axes[1]
    s, se = dns.signed_response, dns.signed_response_se
    ax2.errorbar(pos, s, yerr=se, fmt="o", color="C0", ms=4, label="signed resonant peak")
    xf = np.linspace(min(pos.min(), dns.position_um or pos.min()),
                     max(pos.max(), dns.position_um or pos.max()), 200)
    ax2.plot(xf, dns.signed_fit(xf), "C0-", lw=1, alpha=0.7, label=f"fit (degree {dns.signed_fit.degree})")
    ax2.axhline(0, color="0.5", lw=0.8)
    _dns_line(ax2, dns)
    ax2.set_ylabel(f"signed peak ({spec['amplitude'].attrs.get('units', '')})")
    ax2.legend(fontsize=7, loc="best")
    if contrast is not None:
        _contrast_bars(axes[2], contrast)
    axes[-1].set_xlabel("detection position (µm)")
    return _save(fig, path, dpi=130)


def plot_contrast(result, path, *, title: str | None = None) -> Path:
    """Domain-contrast bars with the D-ESBS lines (Fig. 3b, lower) and the domain-averaged
    amplitude of both domains, trace and retrace, versus position (Fig. 3e)."""
    t = result.table
    pos = t["position"].values
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 7), sharex=True)
    _contrast_bars(a1, result)
    d = result.to_dict()
    g, gp, var = d["gradient_pm_per_um"], d["gradient_pct_per_um"], d["spot_variation_pct"]
    sub = ""
    if g is not None:
        sub = (f"\ngradient at D-ESBS (average): {g:+.3f} pm/µm = {gp:+.2f} %/µm; "
               f"variation over a {result.spot_um:g} µm spot: {var:.1f} %")
    a1.set_title((title or "Domain contrast and D-ESBS") + sub, fontsize=10)
    for s in t.attrs.get("scans", ["trace"]):
        m, c, lbl = _SCAN_STYLE[s]
        a2.plot(pos, t[f"{s}_amp_a"].values, m + "-", color=c, ms=4, label=f"domain A, {lbl}")
        a2.plot(pos, t[f"{s}_amp_b"].values, m + "--", color=c, ms=4, mfc="none",
                label=f"domain B, {lbl}")
    on_lever = {s: zc.position is not None and not result.beyond_free_end(s)["beyond_free_end"]
                for s, zc in result.crossings.items()}
    for s, zc in result.crossings.items():
        if on_lever[s] and s != "average":
            a2.axvline(zc.position, color=_SCAN_STYLE[s][1], ls=":", lw=1)
    za = result.crossings.get("average")
    if za is not None and on_lever.get("average"):
        a2.axvline(za.position, color="k", ls="--", lw=1.5, label="D-ESBS (average)")
    a2.set_ylabel(f"domain-averaged amplitude ({t.attrs.get('units', 'pm')})")
    a2.set_xlabel("detection position (µm)")
    a2.legend(fontsize=7, ncol=2)
    return _save(fig, path, dpi=130)


def plot_load(series, path) -> Path:
    """D-NS and D-ESBS versus load (Fig. 3d), contact resonance versus load with the saturation
    onset (Fig. S4), and domain-averaged amplitude versus position per load (Fig. 3e)."""
    L = series.loads_nn
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.3))
    ax = axes[0]
    dn = [sw.dns if sw is not None else None for sw in series.sweeps]
    beyond = np.array([bool(d is not None and d.beyond_free_end) for d in dn])
    y = np.array([d.position_um if d is not None and d.position_um is not None else np.nan for d in dn])
    lo = np.array([d.ci_um[0] if d is not None and d.ci_um else np.nan for d in dn])
    hi = np.array([d.ci_um[1] if d is not None and d.ci_um else np.nan for d in dn])
    y[beyond] = lo[beyond] = hi[beyond] = np.nan  # not a position on the lever: drawn at the end
    ax.errorbar(L, y, yerr=[y - lo, hi - y], fmt="o-", color="red", capsize=3, label="D-NS")
    if beyond.any():
        ends = np.array([dn[k].free_end_um for k in np.flatnonzero(beyond)])
        ax.plot(L[beyond], ends, "^", color="red", mfc="none", ms=9, ls="none",
                label="D-NS beyond the free end (at the end)")
    for s, (m, c, lbl) in _SCAN_STYLE.items():
        ys, los, his = [], [], []
        for ct in series.contrasts:
            zc = ct.crossings.get(s) if ct is not None else None
            if zc is not None and ct.beyond_free_end(s)["beyond_free_end"]:
                ax.plot(L[len(ys)], ct.free_end_um, "^", color=c, mfc="none", ms=9)
                zc = None  # not a position on the lever: an open triangle at the free end
            ys.append(zc.position if zc is not None and zc.position is not None else np.nan)
            los.append(zc.ci[0] if zc is not None and zc.ci else np.nan)
            his.append(zc.ci[1] if zc is not None and zc.ci else np.nan)
        ys, los, his = map(np.array, (ys, los, his))
        if np.isfinite(ys).any():
            ax.errorbar(L + {"trace": -8, "retrace": 8, "average": 0}[s], ys,
                        yerr=[ys - los, his - ys], fmt=m + "--", color=c, capsize=3, mfc="none",
                        label=f"D-ESBS {lbl}")
    ax.set_xlabel("load (nN)")
    ax.set_ylabel("position (µm)")
    ax.set_title("Operating points vs load")
    ax.legend(fontsize=7)
    ax = axes[1]
    ax.errorbar(L, series.f_cr_hz / 1e3, yerr=series.f_cr_se_hz / 1e3, fmt="s-", color="k", capsize=3)
    on = series.saturation.get("onset_nN")
    if on is not None:
        ax.axvline(on, color="green", ls="--", label=f"saturation onset {on:g} nN")
        ax.legend(fontsize=7)
    ax.set_xlabel("load (nN)")
    ax.set_ylabel("contact resonance (kHz)")
    ax.set_title("Contact resonance vs load")
    ax = axes[2]
    cmap = plt.get_cmap("viridis")
    any_c = False
    for k, ct in enumerate(series.contrasts):
        if ct is None:
            continue
        any_c = True
        t = ct.table
        col = cmap(k / max(len(series.contrasts) - 1, 1))
        p = t["position"].values
        ax.plot(p, t["trace_amp_a"].values, "-", color=col, label=f"{L[k]:g} nN, A")
        ax.plot(p, t["trace_amp_b"].values, "--", color=col, label=f"{L[k]:g} nN, B")
    if not any_c:
        ax.text(0.5, 0.5, "no PFM images in the run", ha="center", va="center",
                transform=ax.transAxes, color="0.4")
    ax.set_xlabel("detection position (µm)")
    ax.set_ylabel("domain-averaged amplitude (pm), trace")
    ax.set_title("Domain amplitude vs position")
    if any_c:
        ax.legend(fontsize=7, ncol=2)
    return _save(fig, path, dpi=120)
