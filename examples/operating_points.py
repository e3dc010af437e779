"""
Operating points: D-NS, S-NS, D-ESBS and S-ESBS (Table 1)
=========================================================

:func:`nullspot.operating_points` gives f_CR, Q, the rebound and the four operating points of one
probe in one contact. For an elastic tip (model m4) and an ever stiffer contact the apex is pinned,
z(x_c) → 0, so the displacement null spot (D-NS) moves onto the tip: Δx = 10.9 µm from the end.
"""

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns

probe = ns.preset("multi75e-g")
stiffnesses = np.logspace(3, 7, 9)
rows = [ns.operating_points(probe, ns.Contact.isotropic(k, tip_model="cone-full"), "m4") for k in stiffnesses]
for k, ops in zip(stiffnesses, rows):
    print(f"k* = {k:8.0e} N/m  f_CR {ops.resonance.frequency / 1e3:6.1f} kHz  "
          f"D-NS {ops.d_ns.from_end_um:6.2f} µm ({ops.d_ns.kind})  "
          f"D-ESBS {ops.d_esbs.from_end_um:6.2f} µm ({ops.d_esbs.kind}) from the end")


def interior(point):
    """Distance from the free end, NaN unless the point is a true (interior) minimum."""
    return point.from_end_um if point.kind == "interior" else np.nan


# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.semilogx(stiffnesses, [interior(o.d_ns) for o in rows], "o-", label="D-NS")
ax.semilogx(stiffnesses, [interior(o.d_esbs) for o in rows], "s-", label="D-ESBS (interior only)")
ax.axhline(probe.tip_setback * 1e6, color="k", lw=0.8, ls="--", label="tip (Δx)")
ax.set(xlabel="k* (N/m)", ylabel="distance from the free end (µm)")
ax.legend()
fig.tight_layout()

# %%
print(f"D-NS at k* = 1e7 N/m, from the free end (µm): {rows[-1].d_ns.from_end_um:.4f}")
