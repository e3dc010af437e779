"""A figure in the style of the paper's Fig. 5b–e from the 3-D model (matplotlib imported lazily).

(b) normalised on-resonance |z| along the lever for several k*; (c) D-NS and D-ESBS (µm from the
end) versus k*, 3-D with the cone field on and off, and the beam model (m4); (d) slope-amplitude
and (e) displacement-amplitude frequency–position maps at one k* with the S-NS/D-NS marked (green).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..probe import Probe, preset

GREEN = "#1a9850"


def figure_fem3d(probe: Probe | None = None, k_stars=(1e3, 1e4, 1e5, 1e6), k_map: float = 1e5,
                 mesh: str | float = "default", path: str | Path | None = None, n_freq: int = 161):
    """Build the figure; returns (matplotlib Figure, data dict). Saves it when ``path`` is given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .compare import separation_vs_kstar
    from .model import FEMModel

    probe = preset("multi75e-g") if probe is None else probe
    model = FEMModel(probe, mesh=mesh)
    sep = separation_vs_kstar(probe, k_stars, mesh, model=model)
    fig, axs = plt.subplots(2, 2, figsize=(10, 7.5))
    ax_b, ax_c, ax_d, ax_e = axs.ravel()
    xc = model.geometry.contact_position / model.geometry.length
    cmap = plt.get_cmap("viridis")
    for i, k in enumerate(k_stars):
        c = model.contact(float(k))
        o = c.operating_points()
        ds = c.solve([o.resonance.frequency])
        z = np.abs(ds.z.values[0])
        ax_b.plot(ds.x_over_l, z / z.max(), color=cmap(i / max(len(k_stars) - 1, 1)), label=f"k* = {k:g} N/m")
        if o.d_ns.kind == "interior":
            ax_b.plot(o.d_ns.x_over_l, o.d_ns.depth, "o", color=GREEN, ms=4)
    ax_b.axvline(xc, color="0.4", ls=":", lw=1)
    ax_b.axvspan(xc, 1.0, color="0.88", zorder=0)
    ax_b.set(xlim=(0.8, 1.0), xlabel="x / L", ylabel="|z| / max|z| at f_CR", title="(b) on-resonance displacement")
    ax_b.legend(fontsize=7)
    ks = sep.k_star.values
    for j, on in enumerate((True, False)):
        ls = "-" if on else "--"
        lab = "cone field on" if on else "cone field off"
        ax_c.semilogx(ks, sep.d_ns_from_end_um.values[:, j], ls, color="k", marker="o", label=f"D-NS (3-D)" if on else None)
        ax_c.semilogx(ks, sep.d_esbs_from_end_um.values[:, j], ls, color="C3", marker="s", label=f"D-ESBS (3-D, {lab})")
    paper = sep.sel(beam_k_cone="paper")
    ax_c.semilogx(ks, paper.beam_d_ns_from_end_um.values, ":", color="k", label="D-NS (beam m4, k_cone 2 kN/m)")
    ax_c.semilogx(ks, paper.beam_d_esbs_from_end_um.values, ":", color="C3", label="D-ESBS (beam m4, k_cone 2 kN/m)")
    ax_c.axhline(probe.tip_setback * 1e6, color="0.4", ls=":", lw=1)
    ax_c.set(xlabel="k* (N/m)", ylabel="distance from the end (µm)", title="(c) D-NS and D-ESBS vs k*")
    ax_c.legend(fontsize=7)
    c = model.contact(float(k_map))
    o = c.operating_points()
    f0 = o.resonance.frequency
    freqs = np.linspace(0.6 * f0, 1.4 * f0, n_freq)
    ds = c.solve(freqs)
    X, F = ds.x_over_l.values, freqs / 1e3
    for ax, var, label, pt, tag in ((ax_d, "dz_dx", "|∂z/∂x| (log)", o.s_ns, "(d) slope amplitude"),
                                    (ax_e, "z", "|z| (log)", o.d_ns, "(e) displacement amplitude")):
        A = np.log10(np.abs(ds[var].values) + 1e-300)
        m = ax.pcolormesh(X, F, A, shading="auto", cmap="magma", vmin=np.percentile(A, 5), vmax=A.max())
        fig.colorbar(m, ax=ax, label=label)
        ax.axhline(f0 / 1e3, color="w", lw=0.6, ls="--")
        if pt.kind == "interior":
            ax.plot(pt.x_over_l, f0 / 1e3, "o", color=GREEN, ms=6, mec="k")
        ax.axvline(xc, color="w", ls=":", lw=0.8)
        ax.set(xlabel="x / L", ylabel="frequency (kHz)", title=f"{tag}, k* = {k_map:g} N/m")
    info = model.info()
    fig.suptitle(f"3-D FE model (NGSolve), {probe.name}: mesh {info['mesh']} — {info['n_elements']} tetrahedra, "
                 f"{c.system.n_dofs} displacement + {model.field.n_dofs} potential DOFs", fontsize=9)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig, {"separation": sep, "map": ds, "operating_points": o.to_dict()}
