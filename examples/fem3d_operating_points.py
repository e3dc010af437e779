"""3-D FE model of the Multi75E-G probe at one contact stiffness, next to the beam model (m4).

Needs the fem3d extra (pip install 'nullspot[fem3d]'). Runs on the coarse mesh in a few seconds.
"""

import nullspot as ns
from nullspot.fem3d import FEMModel

probe = ns.preset("multi75e-g")
model = FEMModel(probe, mesh="coarse")
contact = model.contact(1e5)  # kx = ky = kz = 1e5 N/m
for cone_field in (True, False):
    ops = contact.operating_points(cone_field=cone_field)
    print(f"3-D (cone field {'on ' if cone_field else 'off'}): f_CR = {ops.resonance.frequency / 1e3:.1f} kHz, "
          f"D-NS {ops.d_ns.from_end_um:.2f} µm, D-ESBS {ops.d_esbs.from_end_um:.2f} µm from the end, "
          f"rebound {ops.rebound:.3f}  ({ops.info['n_dofs']} DOFs, mesh {ops.info['mesh']})")
beam = ns.operating_points(probe, ns.Contact.isotropic(1e5, tip_model="cone-full", cone_lateral_stiffness=2e3), "m4")
print(f"beam m4:             f_CR = {beam.resonance.frequency / 1e3:.1f} kHz, D-NS {beam.d_ns.from_end_um:.2f} µm, "
      f"D-ESBS {beam.d_esbs.from_end_um:.2f} µm, rebound {beam.rebound:.3f}")
ds = contact.solve([30e3, contact.resonance().frequency])  # same layout as ns.solve
print(ds.z.dims, ds.sizes["x"], "positions")
