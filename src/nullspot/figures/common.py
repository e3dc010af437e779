"""Shared figure style and helpers (matplotlib, Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..contact import Contact  # noqa: E402
from ..probe import preset  # noqa: E402

plt.rcParams.update({"figure.dpi": 110, "savefig.dpi": 130, "font.size": 9, "axes.titlesize": 9,
                     "axes.labelsize": 9, "legend.fontsize": 8, "axes.grid": False})

#: Table S1 contacts.
FIG1_CONTACT = Contact(normal_stiffness=1500.0)  # frictionless k2 = 0, rigid tip
FIG1_LABEL = "Table S1 Fig. 1 contact: k1 = 1500 N/m, k2 = 0 (frictionless), rigid tip, m3"
ELASTIC_LABEL = "elastic-tip contact: k1 = k2 = k* through the cone (k_cone = 2 kN/m, full 2×2), m4"
GREEN = "#1a9850"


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


def new(nrows=1, ncols=1, **kw):
    fig, axes = plt.subplots(nrows, ncols, constrained_layout=True, **kw)
    return fig, axes


def suptitle(fig, paper: str, contact_model: str) -> None:
    fig.suptitle(f"{paper}\n{contact_model}", fontsize=9)
