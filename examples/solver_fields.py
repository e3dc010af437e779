"""
Solver and fields: the free lever's resonance
=============================================

:func:`nullspot.solve` returns the complex deflection z and its derivatives z′, z″, z‴ (Eq. S1) on
dims ``(frequency, x)``. Here the lever is out of contact (k* = 0) and driven by the
body-electrostatic line load (Eq. S4); the peak of :math:`|z(L)|` over frequency is the free resonance, which
the preset fixes at 75 kHz: the lever mass is derived from it with β₁L = 1.8751.
"""

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns

probe = ns.preset("multi75e-g")
free = ns.Contact(normal_stiffness=0.0, normal_damping=0.0)
drive = ns.Drive.body_electrostatic(1.0, 1.0)  # 1 V AC, 1 V tip-sample potential difference
frequencies = np.linspace(60e3, 90e3, 601)
ds = ns.solve(probe, free, drive, frequencies, model="m3")

# %%
# Amplitude at the free end versus frequency, and the mode shape at the peak.
tip = np.abs(ds.z.isel(x=-1))
peak_hz = float(ds.frequency[int(np.argmax(tip.values))])
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.5))
ax1.semilogy(ds.frequency / 1e3, tip)
ax1.set(xlabel="frequency (kHz)", ylabel="|z(L)| (m)", title="free-end response")
shape = np.abs(ds.z.sel(frequency=peak_hz))
ax2.plot(ds.x * 1e6, shape / shape.max())
ax2.set(xlabel="x (µm)", ylabel="|z| / max", title=f"mode shape at {peak_hz / 1e3:.2f} kHz")
fig.tight_layout()

# %%
# The one number (its test compares it with the preset's 75 kHz).
print(f"free resonance from the fields (kHz): {peak_hz / 1e3:.3f}")
