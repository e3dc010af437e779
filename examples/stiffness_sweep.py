"""
Stiffness sweep: f_CR from free to pinned
=========================================

:func:`nullspot.studies.sweeps.stiffness_sweep` evaluates the contact resonance and the operating
points over a grid of contact stiffnesses k1 in one vectorised batch. With the contact at the free
end and no tilt (model m1, φ = 0) the lever goes from clamped–free (75 kHz) to clamped–pinned:
f → 75 kHz × (3.9266 / 1.8751)² = 328.9 kHz.
"""

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns
from nullspot.studies.sweeps import SweepSpec, stiffness_sweep

probe = ns.preset("multi75e-g").replace(tilt=0.0)
spec = SweepSpec(probe, ns.Contact(1.0, normal_damping=0.0), model="m1")
k1 = np.logspace(-1, 8, 46)
ds = stiffness_sweep(spec, k1, workers=1)

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.semilogx(ds.k1, ds.f_cr_hz / 1e3)
ax.axhline(75 * (3.926602312 / 1.875104069) ** 2, color="k", ls="--", lw=0.8, label="clamped–pinned")
ax.set(xlabel="k1 (N/m)", ylabel="f_CR (kHz)", title="m1, no tilt")
ax.legend()
fig.tight_layout()

# %%
print(f"f_CR at k1 = 1e8 N/m (kHz): {float(ds.f_cr_hz[-1]) / 1e3:.3f}")
