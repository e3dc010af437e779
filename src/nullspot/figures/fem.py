"""The 3-D model in the figures: Fig. 5 and the finite-element overlays of Figs. S14a and S15.

The paper compares the beam model with COMSOL; here the comparison is with nullspot's own 3-D
model (:mod:`nullspot.fem3d`, NGSolve), on its coarse mesh and a few k* so that the figures stay
quick. A 3-D run takes tens of seconds, so its results are cached on disk by
:func:`nullspot.fem3d.cache.cached`, keyed by everything they depend on — the probe, the contacts,
the mesh level, the package version, the source of ``nullspot.fem3d`` and of the functions here
that run it — so an edit of the 3-D model or of the probe recomputes them. Concurrent figure
workers wait for each other on a lock file instead of computing the same 3-D model twice. Without the ``fem3d`` extra, Fig. 5 is skipped and S14a/S15
say in the figure that the 3-D overlay is not drawn.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..contact import Contact
from ..nulls import operating_points_batch, separation_um
from ..solver import BeamModel
from .common import (GREEN, ORANGE, PAPER_SEPARATION_UM, attr, finish, mark_contact, multi75, new, paper_band,
                     suptitle)

#: Mesh level and stiffnesses of the 3-D runs in the figures (coarse: seconds per contact).
FEM_MESH = "coarse"
FIG5_K_STARS = (1e3, 1e4, 1e5, 1e6, 1e7)
NOT_INSTALLED = "3-D FE overlay not drawn: the fem3d extra is not installed (pip install 'nullspot[fem3d]')"


def fem_available() -> bool:
    """True when the fem3d extra (NGSolve, Netgen) is installed; imports neither (workers fork later)."""
    from importlib.util import find_spec

    return find_spec("ngsolve") is not None and find_spec("netgen") is not None


def _cached(key: dict, compute) -> xr.Dataset:
    """:func:`nullspot.fem3d.cache.cached`, keyed also by the source of the functions here that run the 3-D model."""
    from ..fem3d.cache import cached

    return cached(key, compute, functions=(fem_profiles, _on_resonance_profile, _fig5_compute, _probe_edges))


def _on_resonance_profile(solution) -> tuple[np.ndarray, np.ndarray, object]:
    """x/L, |z|/max at the 3-D f_CR (piezo drive) and the resonance of one 3-D contact."""
    res = solution.resonance()
    z = np.abs(solution.solve([res.frequency]).z.values[0])
    return solution.x_over_l, z / z.max(), res


def fem_profiles(probe, springs: list[tuple[float, float]], what: str) -> xr.Dataset:
    """On-resonance |z|/max of the 3-D model for contacts (k_normal, k_lateral) in N/m, and f_CR."""
    from ..fem3d.mechanics import DEFAULT_NORMAL_DAMPING, ContactSprings

    def compute():
        from ..fem3d import FEMModel

        model = FEMModel(probe, mesh=FEM_MESH)
        shapes, fcr = [], []
        for kn, kl in springs:
            xl, z, res = _on_resonance_profile(model.contact(ContactSprings(kl, kl, kn, cz=DEFAULT_NORMAL_DAMPING)))
            shapes.append(z)
            fcr.append(res.frequency)
        return xr.Dataset(
            {"shape": (("contact", "x_fem"), np.array(shapes), {"units": "1", "long_name": "|z|/max at f_CR (3-D)"}),
             "f_cr_hz": ("contact", np.array(fcr), {"units": "Hz"}),
             "k_normal": ("contact", [s[0] for s in springs], {"units": "N/m"}),
             "k_lateral": ("contact", [s[1] for s in springs], {"units": "N/m"})},
            coords={"x_fem": ("x_fem", xl, {"units": "1", "long_name": "x/L of the 3-D top centre line"})},
            attrs={"mesh": FEM_MESH, **{f"mesh_{k}": v for k, v in model.m3d.summary().items() if k != "sizes_um"}})

    return _cached({"what": what, "probe": probe.to_lab_units(), "springs": springs, "mesh": FEM_MESH}, compute)


def fem_overlay(ds: xr.Dataset, probe, springs: list[tuple[float, float]], what: str) -> xr.Dataset:
    """``ds`` with the 3-D profiles as ``fem_shape`` (contact, x_fem), or a note when fem3d is missing."""
    if not fem_available():
        ds.attrs["fem3d"] = NOT_INSTALLED
        return ds
    fe = fem_profiles(probe, springs, what)
    ds["fem_shape"] = fe["shape"].assign_attrs(long_name=f"3-D FE (nullspot fem3d, {FEM_MESH} mesh) |z|/max at its f_CR")
    ds["fem_f_cr_hz"] = fe["f_cr_hz"]
    ds.attrs["fem3d"] = f"nullspot fem3d, {FEM_MESH} mesh, {int(fe.attrs['mesh_n_elements'])} tetrahedra"
    return ds


def draw_fem_profile(ax, ds: xr.Dataset, i: int, label: bool = True) -> None:
    """The 3-D profile ``i`` in grey under the beam curves, or the note that it is not drawn."""
    if "fem_shape" in ds:
        ax.plot(ds.x_fem.values, ds.fem_shape.values[i], color="0.55", lw=2.8, alpha=0.7, zorder=1,
                label=f"3-D FE ({ds.attrs.get('fem3d', 'nullspot fem3d')})" if label else None)
    elif label:
        ax.text(0.02, 0.02, str(ds.attrs.get("fem3d", NOT_INSTALLED)), transform=ax.transAxes, fontsize=6.5,
                color="tab:red", va="bottom", wrap=True)


# -- Fig. 5 -------------------------------------------------------------------------------------


def _probe_edges(model) -> np.ndarray:
    """(edge, end, (x, z)) in µm: every edge of the probe's tetrahedra, seen from the side."""
    from itertools import combinations

    from ngsolve import VOL

    mesh = model.m3d.mesh
    edges = sorted({tuple(sorted(pair)) for el in mesh.Elements(VOL) if el.mat == "probe"
                    for pair in combinations([v.nr for v in el.vertices], 2)})
    pts = np.array([mesh.vertices[n].point for n in range(mesh.nv)])[:, [0, 2]]
    return pts[np.array(edges)]


def _fig5_compute(probe, k_stars) -> xr.Dataset:
    from ..fem3d import FEMModel

    model = FEMModel(probe, mesh=FEM_MESH)
    nk = len(k_stars)
    shapes = []
    fields = {k: np.full((nk, 2), np.nan) for k in ("d_ns_from_end_um", "d_esbs_from_end_um", "rebound", "f_cr_hz")}
    kinds = {k: np.full((nk, 2), "none", dtype=object) for k in ("d_ns_kind", "d_esbs_kind")}
    for i, k in enumerate(k_stars):
        c = model.contact(float(k))
        xl, z, _ = _on_resonance_profile(c)
        shapes.append(z)
        for j, on in enumerate((True, False)):
            o = c.operating_points(cone_field=on)
            for p in ("d_ns", "d_esbs"):
                pt = getattr(o, p)
                fields[f"{p}_from_end_um"][i, j] = pt.from_end_um
                kinds[f"{p}_kind"][i, j] = pt.kind
            fields["rebound"][i, j] = o.rebound
            fields["f_cr_hz"][i, j] = o.resonance.frequency
    edges = _probe_edges(model)
    dims = ("k_star", "cone_field")
    data = {k: (dims, v) for k, v in fields.items()}
    data.update({k: (dims, v.astype(str)) for k, v in kinds.items()})
    data["shape"] = (("k_star", "x_fem"), np.array(shapes), {"units": "1", "long_name": "|z|/max at the 3-D f_CR"})
    data["edge_x_um"] = (("edge", "end"), edges[..., 0], {"units": "um", "long_name": "x of the probe mesh edges"})
    data["edge_z_um"] = (("edge", "end"), edges[..., 1], {"units": "um", "long_name": "z of the probe mesh edges"})
    info = model.info()
    return xr.Dataset(data, coords={"k_star": ("k_star", np.asarray(k_stars, float), {"units": "N/m"}),
                                    "cone_field": ("cone_field", [1, 0], {"units": "1", "long_name": "cone's field on (1) / off (0)"}),
                                    "x_fem": ("x_fem", xl, {"units": "1"})},
                      attrs={"mesh": FEM_MESH, "n_elements": info["n_elements"], "n_probe_elements": info["n_probe_elements"],
                             "thickness_um": info["thickness_um"], "tip_shape": info["tip_shape"],
                             "tip_half_angle_deg": info["tip_half_angle_deg"],
                             "contact_x_over_l": model.geometry.contact_position / model.geometry.length})


def data_fig5() -> xr.Dataset:
    probe = multi75()
    ks = FIG5_K_STARS
    ds = _cached({"what": "fig5", "probe": probe.to_lab_units(), "k_stars": list(ks), "mesh": FEM_MESH},
                lambda: _fig5_compute(probe, ks))
    bm = BeamModel(probe, Contact(normal_stiffness=1.0, tip_model="cone-full"), "m4",
                   normal_stiffness=np.asarray(ks), lateral_stiffness=np.asarray(ks))
    beam = operating_points_batch(bm)
    for p in ("d_ns", "d_esbs"):
        ds[f"beam_{p}_from_end_um"] = ("k_star", [getattr(o, p).from_end_um for o in beam], {"units": "um"})
        ds[f"beam_{p}_kind"] = ("k_star", np.array([getattr(o, p).kind for o in beam], dtype=str))
    ds["beam_separation_um"] = ("k_star", [o.separation_um for o in beam],
                                {"units": "um", "long_name": "beam m4 D-NS − D-ESBS, NaN unless both interior"})
    ds["separation_um"] = (ds.d_ns_kind.dims, separation_um(ds.d_ns_from_end_um, ds.d_ns_kind, ds.d_esbs_from_end_um,
                                                             ds.d_esbs_kind),
                           {"units": "um", "long_name": "3-D D-NS − D-ESBS, NaN unless both interior"})
    return finish(ds, "fig5", {"a": "3-D probe mesh (side view of the edges of the probe's tetrahedra)",
                               "b": "3-D on-resonance |z|/max near the tip per k*",
                               "c": "D-NS and D-ESBS vs k*: 3-D with the cone's field on/off, beam m4",
                               "d": "D-NS − D-ESBS vs k*: 3-D cone field on/off, beam m4, paper's FE band"},
                  probe_name=probe.name, probe_length=probe.length, contact_from_end_um=probe.tip_setback * 1e6,
                  beam_model="m4 (k1 = k2 = k*, k_cone = 2 kN/m)", paper_separation_um=list(PAPER_SEPARATION_UM))


def _points(ax, k, y, kind, **kw):
    """Interior points joined by a line; boundary minima as open markers, never joined."""
    k, y = np.asarray(k, float), np.asarray(y, float)
    inner = np.asarray(kind).astype(str) == "interior"
    line = ax.semilogx(np.where(inner, k, np.nan), np.where(inner, y, np.nan), marker=kw.pop("marker", "o"), **kw)[0]
    edge = ~inner & np.isfinite(y)
    ax.semilogx(k[edge], y[edge], "x", ls="none", color=line.get_color(), ms=7, mew=1.5)
    return line


def draw_fig5(ds: xr.Dataset):
    import matplotlib

    fig, axes = new(2, 2, figsize=(11, 7.6))
    a, b, c, d = axes.ravel()
    from matplotlib.collections import LineCollection

    a.add_collection(LineCollection(np.stack([ds.edge_x_um.values, ds.edge_z_um.values], axis=-1), lw=0.4,
                                    color="0.25"))
    a.autoscale_view()
    tip = a.inset_axes([0.04, 0.1, 0.3, 0.62])
    tip.add_collection(LineCollection(np.stack([ds.edge_x_um.values, ds.edge_z_um.values], axis=-1), lw=0.5,
                                      color="0.25"))
    xmax = float(ds.edge_x_um.max())
    tip.set(xlim=(xmax - 25, xmax + 1), ylim=(float(ds.edge_z_um.min()) - 1, float(ds.edge_z_um.max()) + 1),
            aspect="equal", title="tip, to scale", xticks=[], yticks=[])
    tip.title.set_fontsize(7)
    a.set_xlabel("x (µm)")
    a.set_ylabel("z (µm)")
    a.set_title(f"(a) 3-D probe mesh: {int(attr(ds, 'n_probe_elements'))} probe tetrahedra "
                f"({ds.attrs['tip_shape']} tip, half-angle {attr(ds, 'tip_half_angle_deg'):.0f}°)")
    ks = ds.k_star.values
    cmap = matplotlib.colormaps["viridis"]
    for i, k in enumerate(ks):
        b.plot(ds.x_fem.values, ds.shape.values[i], color=cmap(i / max(len(ks) - 1, 1)), label=f"k* = {k:g} N/m")
        if str(ds.d_ns_kind.values[i, 0]) == "interior":
            b.plot(1 - ds.d_ns_from_end_um.values[i, 0] * 1e-6 / attr(ds, "probe_length"), 0.0, "o", color=GREEN, ms=5)
    mark_contact(b, attr(ds, "contact_x_over_l"))
    near = ds.x_fem.values >= 0.8
    b.set(xlim=(0.8, 1.0), ylim=(0, 1.1 * float(ds.shape.values[:, near].max())), xlabel="x/L", ylabel="|z| / max|z| at the 3-D f_CR",
          title="(b) on-resonance displacement near the tip (● D-NS)")
    b.legend(fontsize=7)
    for j, (on, ls, mk) in enumerate(((1, "-", "o"), (0, "--", "^"))):
        lab = "cone field on" if on else "cone field off"
        if on:
            _points(c, ks, ds.d_ns_from_end_um.values[:, j], ds.d_ns_kind.values[:, j], color="k", ls=ls,
                    label="D-NS (3-D)")
        _points(c, ks, ds.d_esbs_from_end_um.values[:, j], ds.d_esbs_kind.values[:, j], color="tab:red", ls=ls,
                marker="s" if on else "v", label=f"D-ESBS (3-D, {lab})")
        d.semilogx(ks, ds.separation_um.values[:, j], ls=ls, marker=mk, color="tab:red", label=f"3-D, {lab}")
    _points(c, ks, ds.beam_d_ns_from_end_um.values, ds.beam_d_ns_kind.values, color="k", ls=":", marker=".",
            label="D-NS (beam m4)")
    _points(c, ks, ds.beam_d_esbs_from_end_um.values, ds.beam_d_esbs_kind.values, color=ORANGE, ls=":", marker=".",
            label="D-ESBS (beam m4)")
    c.axhline(attr(ds, "contact_from_end_um"), color="0.4", ls=":", lw=1, label="contact")
    c.set(xlabel="k* (N/m)", ylabel="distance from the free end (µm)",
          title="(c) D-NS and D-ESBS vs k* (× no interior minimum)")
    c.legend(fontsize=7)
    paper_band(d, ds.attrs["paper_separation_um"], "separation", "tab:blue")
    d.semilogx(ks, ds.beam_separation_um.values, ":", marker=".", color=ORANGE, label="beam m4")
    d.axhline(0, color="0.6", lw=0.7)
    d.set(xlabel="k* (N/m)", ylabel="D-NS − D-ESBS (µm)", title="(d) separation vs k* (gaps: no interior D-ESBS)")
    d.legend(fontsize=7)
    suptitle(fig, f"Fig. 5 (3-D model) {ds.attrs['probe_name']}: nullspot fem3d, {ds.attrs['mesh']} mesh, "
                  f"{int(attr(ds, 'n_elements'))} tetrahedra", f"beam model: {ds.attrs['beam_model']}")
    return fig
