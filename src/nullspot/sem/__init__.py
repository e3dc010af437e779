"""Probe geometry from SEM images (issue #7) and an SEM-derived surface mesh for a 3-D model.

Quick use::

    from nullspot import sem
    top = sem.measure_top_view(sem.load_image("top.tif"))          # L, w, end shape, Δx
    side = sem.measure_side_view(sem.load_image("side.tif"))       # H, cone half-angle, t, Δx
    geom = sem.combine(top, side)                                   # + k, f_free from a base probe
    probe = geom.to_probe()                                         # a nullspot.Probe
    mesh = sem.surface_mesh(sem.shape_from_geometry(geom))          # closed lever+tip surface
    sem.write_stl(mesh, "probe.stl")

Needs scikit-image, tifffile and trimesh (matplotlib for overlays); the nullspot core does not.
"""

from .errors import (
    FeatureNotFoundError,
    LeverCutOffError,
    ScaleError,
    SEMError,
    SEMWarning,
    TipNotVisibleWarning,
)
from .images import SEMImage, from_array, load_image, write_tiff
from .measurement import Measurement
from .mesh import LeverShape, Silhouette, mesh_summary, shape_from_geometry, silhouettes, surface_mesh, visual_hull, write_stl
from .probe_geometry import ProbeGeometry, combine
from .side_view import SideView, measure_side_view
from .synthetic import LeverGeometry, SyntheticImage, render_side_view, render_top_view
from .top_view import TopView, measure_top_view

__all__ = [
    "FeatureNotFoundError", "LeverCutOffError", "ScaleError", "SEMError", "SEMWarning", "TipNotVisibleWarning",
    "SEMImage", "from_array", "load_image", "write_tiff", "Measurement",
    "LeverShape", "Silhouette", "mesh_summary", "shape_from_geometry", "silhouettes", "surface_mesh",
    "visual_hull", "write_stl", "ProbeGeometry", "combine", "SideView", "measure_side_view",
    "LeverGeometry", "SyntheticImage", "render_side_view", "render_top_view", "TopView", "measure_top_view",
]
