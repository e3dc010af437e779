"""
The 3-D model: operating points of an FE probe
==============================================

:mod:`nullspot.fem3d` is an open 3-D counterpart of the paper's COMSOL model: a lever with a
pyramidal tip above a grounded plane, Laplace's equation in the air, the electrostatic traction on
body, overhang and cone, and frequency-domain elasticity with apex springs k*. It needs the
``fem3d`` extra (``pip install "nullspot[fem3d]"``); on the coarse mesh one k* takes seconds. Its
D-NS is compared with the beam model m4 (see :doc:`/fem3d`).
"""

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns
from nullspot.fem3d import FEMModel

probe = ns.preset("multi75e-g")
contact = FEMModel(probe, mesh="coarse").contact(1e5)  # kx = ky = kz = 1e5 N/m
ops = contact.operating_points()
print(f"3-D: f_CR {ops.resonance.frequency / 1e3:.1f} kHz, D-ESBS {ops.d_esbs.from_end_um:.2f} µm, "
      f"rebound {ops.rebound:.3f} ({ops.info['n_dofs']} DOFs)")

# %%
# Displacement profiles on resonance, 3-D versus beam.
ds = contact.solve([ops.resonance.frequency])
beam_contact = ns.Contact.isotropic(1e5, tip_model="cone-full")
beam = ns.solve(probe, beam_contact, ns.Drive(sample_normal=1e-12),
                ns.contact_resonance(probe, beam_contact, "m4").frequency, model="m4")
fig, ax = plt.subplots(figsize=(6, 3.5))
for label, d in (("3-D", ds), ("beam m4", beam)):
    z = np.abs(d.z.isel(frequency=0))
    ax.plot(d.x * 1e6, z / z.max(), label=label)
ax.set(xlabel="x (µm)", ylabel="|z| / max", title="on resonance, k* = 1e5 N/m")
ax.legend()
fig.tight_layout()

# %%
print(f"3-D D-NS from the free end (µm): {ops.d_ns.from_end_um:.3f}")
