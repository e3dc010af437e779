"""
SEM measurement: probe geometry from images
===========================================

:mod:`nullspot.sem` measures lever length, width, tip set-back and tip height (with uncertainties)
from a top-view and a side-view SEM image and turns them into a :class:`nullspot.Probe`
(``nullspot sem-measure TOP.tif --side SIDE.tif``). Here the images are rendered from a known
geometry, so the measurement can be checked; render at your own SEM's magnification and blur
before trusting the numbers. Needs the ``sem`` extra.
"""

import matplotlib.pyplot as plt

from nullspot import sem

truth = sem.LeverGeometry(length_um=225.0, width_um=28.0, tip_height_um=12.0, tip_setback_um=10.9)
top_img = sem.render_top_view(truth, scale_um_per_px=0.3, rotation_deg=2.0, streaks=5, noise=0.05, seed=1)
side_img = sem.render_side_view(truth, scale_um_per_px=0.1, rotation_deg=-1.0, noise=0.05, seed=2)

top = sem.measure_top_view(sem.from_array(top_img.data, top_img.scale_um_per_px))
side = sem.measure_side_view(sem.from_array(side_img.data, side_img.scale_um_per_px))
geom = sem.combine(top, side)
for name, true in [("length", truth.length_um), ("width", truth.width_um),
                   ("tip_setback", truth.tip_setback_um), ("tip_height", truth.tip_height_um)]:
    print(f"{name:12s} true {true:7.2f} µm   measured {getattr(geom, name)}")

# %%
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.5))
ax1.imshow(top_img.data, cmap="gray")
ax1.set(title="rendered top view", xticks=[], yticks=[])
ax2.imshow(side_img.data, cmap="gray")
ax2.set(title="rendered side view", xticks=[], yticks=[])
fig.tight_layout()
print(geom.to_probe())

# %%
print(f"measured tip set-back (µm): {geom.tip_setback.value:.3f}")
