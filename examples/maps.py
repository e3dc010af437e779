"""
Maps: amplitude over frequency and position
===========================================

:func:`nullspot.studies.maps.frequency_position_map` solves the lever on a (frequency, x) grid and
returns amplitude and phase of the slope and of the displacement (the paper's Fig. 2 maps). Here a
spring-supported lever (model m1, no tilt, k1 = 100 N/m, no damping): its resonance is the root
of the classical frequency equation of a clamped beam with an end spring, which the test solves.
"""

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns
from nullspot.studies.maps import frequency_position_map

probe = ns.preset("multi75e-g").replace(tilt=0.0)
contact = ns.Contact(100.0, normal_damping=0.0)
ds = frequency_position_map(probe, contact, "m1", f_range=(250e3, 320e3), n_frequencies=701, n_positions=200)

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
mesh = ax.pcolormesh(ds.x * 1e6, ds.frequency / 1e3, np.log10(ds.z_amplitude + 1e-18), shading="auto")
fig.colorbar(mesh, label="log10 |z| (m)")
ax.set(xlabel="x (µm)", ylabel="frequency (kHz)", title="displacement amplitude, m1, k1 = 100 N/m")
fig.tight_layout()

# %%
peak = float(ds.frequency[int(np.argmax(ds.z_amplitude.isel(x=-1).values))])
print(f"map peak at the free end (kHz): {peak / 1e3:.2f}")
