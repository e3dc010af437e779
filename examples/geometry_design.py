"""
Geometry design: where do the nulls go when the tip moves?
==========================================================

:func:`nullspot.studies.design.design_study` evaluates the operating points over a grid of probe
parameters. Moving the tip set-back Δx at a stiff contact (k* = 1e6 N/m, elastic tip) moves the
D-NS with it one for one — a stiff contact pins the apex — while the D-ESBS lags behind at softer
contacts. The printed number is the slope d(D-NS)/d(Δx).
"""

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns
from nullspot.studies.design import design_study

probe = ns.preset("multi75e-g")
setbacks = np.linspace(5e-6, 20e-6, 7)
ds = design_study(probe, {"tip_setback": setbacks}, ns.Contact.isotropic(1e6, tip_model="cone-full"), "m4", workers=1)
print(ds.data_vars)

# %%
d_ns = ds.d_ns_from_end_um.values
d_esbs = ds.d_esbs_from_end_um.values
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(setbacks * 1e6, d_ns, "o-", label="D-NS")
ax.plot(setbacks * 1e6, d_esbs, "s-", label="D-ESBS")
ax.plot(setbacks * 1e6, setbacks * 1e6, "k--", lw=0.8, label="tip")
ax.set(xlabel="tip set-back Δx (µm)", ylabel="from the free end (µm)", title="k* = 1e6 N/m")
ax.legend()
fig.tight_layout()

# %%
slope = np.polyfit(setbacks * 1e6, d_ns, 1)[0]
print(f"d(D-NS)/d(setback): {slope:.4f}")
