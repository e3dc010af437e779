"""Render SEM-like images of a known probe, measure them, and compare: the pipeline's check.

Run it at your own SEM's magnification (scale_um_per_px) and blur before trusting the numbers.
"""

from nullspot import sem

truth = sem.LeverGeometry(length_um=225.0, width_um=28.0, tip_height_um=12.0, tip_setback_um=10.9)
top_img = sem.render_top_view(truth, scale_um_per_px=0.3, rotation_deg=2.0, streaks=5, noise=0.05, seed=1)
side_img = sem.render_side_view(truth, scale_um_per_px=0.1, rotation_deg=-1.0, noise=0.05, seed=2)

top = sem.measure_top_view(sem.from_array(top_img.data, top_img.scale_um_per_px))
side = sem.measure_side_view(sem.from_array(side_img.data, side_img.scale_um_per_px))
geom = sem.combine(top, side)

for name, true in [("length", truth.length_um), ("width", truth.width_um),
                   ("tip_setback", truth.tip_setback_um), ("tip_height", truth.tip_height_um)]:
    m = getattr(geom, name)
    print(f"{name:12s} true {true:7.2f} µm   measured {m:.2f}   error {m.value - true:+.2f} µm")

mesh = sem.surface_mesh(sem.shape_from_geometry(geom), voxel_um=0.5)
print(f"surface mesh: watertight={mesh.is_watertight}, volume {mesh.volume:.0f} µm³")
print(geom.to_probe())
