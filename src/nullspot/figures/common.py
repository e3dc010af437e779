"""Shared figure style, the paper's reference numbers, and helpers (matplotlib, Agg backend).

Every figure is two functions: ``data_NAME()`` computes an ``xarray.Dataset`` holding everything
the figure shows (each panel's data and coordinates, the values of every marker and label, units
on every variable), and ``draw_NAME(ds)`` draws the figure from that Dataset alone, so that
``nullspot figures --from-nc DIR`` redraws the PNG from ``DIR/NAME.nc``.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..contact import Contact  # noqa: E402
from ..probe import preset  # noqa: E402
from ..studies.provenance import with_units  # noqa: E402

plt.rcParams.update({"figure.dpi": 110, "savefig.dpi": 130, "font.size": 9, "axes.titlesize": 9,
                     "axes.labelsize": 9, "legend.fontsize": 8, "axes.grid": False})

#: Table S1 contacts.
FIG1_CONTACT = Contact(normal_stiffness=1500.0)  # frictionless k2 = 0, rigid tip
FIG1_LABEL = "Table S1 Fig. 1 contact: k1 = 1500 N/m, k2 = 0 (frictionless), rigid tip, m3"
ELASTIC_LABEL = "elastic-tip contact: k1 = k2 = k* through the cone (k_cone = 2 kN/m, full 2×2), m4"
GREEN = "#1a9850"
ORANGE = "tab:orange"

#: Reference numbers the paper states (finite-element/COMSOL results and read-offs), drawn "paper".
PAPER_SEPARATION_UM = (2.5, 3.5)  # D-NS − D-ESBS band of the FE model, Figs. S9b, S10b, S17
PAPER_REBOUND = (0.14, 0.20)  # on-resonance rebound |z(L)|/max of the FE model, Fig. S17 (≈ 0.17, Fig. S10a)
PAPER_DESBS_ONSET = 2.7e3  # N/m: an interior D-ESBS exists only above k1 ≈ 2.7 kN/m, Fig. S3b
PAPER_K_CONE = 2e3  # N/m: the paper's rebound-matched cone stiffness, Fig. S10a


def multi75():
    return preset("multi75e-g")


def elastic(k: float) -> Contact:
    return Contact.isotropic(k, tip_model="cone-full")


def mark_contact(ax, xc_over_l: float, overhang: bool = True) -> None:
    """Dotted line at the contact and a grey band over the overhang (x/L axis)."""
    ax.axvline(xc_over_l, color="0.4", ls=":", lw=1)
    if overhang:
        ax.axvspan(xc_over_l, 1.0, color="0.85", zorder=0)


def vline(ax, x, **kw):
    if x is not None and np.isfinite(x):
        ax.axvline(x, **kw)


def paper_band(ax, band, what: str, color: str, horizontal: bool = True, **kw):
    """Shade a band the paper states and label it "paper"."""
    span = ax.axhspan if horizontal else ax.axvspan
    return span(float(band[0]), float(band[1]), color=color, alpha=0.18, zorder=0, lw=0,
                label=f"paper (FE): {what} {float(band[0]):g}–{float(band[1]):g}", **kw)


def branch(ax, k, y, kind, marker="x", ms=4, **kw):
    """A null-position branch versus stiffness: a curve through interior points only, and a marker
    (no line) where the minimum is not interior (edge of the window or no response)."""
    k, y = np.asarray(k, float), np.asarray(y, float)
    inner = np.asarray(kind).astype(str) == "interior"
    line = ax.semilogx(np.where(inner, k, np.nan), np.where(inner, y, np.nan), **kw)[0]
    edge = ~inner & np.isfinite(y)
    mfc = "none" if marker in ("o", "s", "D") else line.get_color()
    ax.semilogx(k[edge], y[edge], marker, ls="none", color=line.get_color(), mfc=mfc, ms=ms)
    return line


def new(nrows=1, ncols=1, **kw):
    fig, axes = plt.subplots(nrows, ncols, constrained_layout=True, **kw)
    return fig, axes


def suptitle(fig, paper: str, contact_model: str) -> None:
    fig.suptitle(f"{paper}\n{contact_model}", fontsize=9)


def caption(fig, text: str, width: int = 150) -> None:
    """A caption under the panels (space reserved by the layout), wrapped to ``width`` characters."""
    import textwrap

    lines = [ln for para in text.split("\n") for ln in textwrap.wrap(para, width)]
    fig.supxlabel("\n".join(lines), fontsize=7.5, color="0.2")


def finish(ds, figure: str, panels: dict[str, str], **attrs):
    """The figure's Dataset: its name, one description per panel, attributes, units everywhere."""
    ds.attrs.update({"figure": figure, **{f"panel_{k}": v for k, v in panels.items()}, **attrs})
    return with_units(ds)


def attr(ds, key: str) -> float:
    """A numeric attribute as a float (netCDF gives numpy scalars back)."""
    return float(np.asarray(ds.attrs[key]).ravel()[0])
