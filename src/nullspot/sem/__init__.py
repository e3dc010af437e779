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

from __future__ import annotations

from .._lazy import lazy_exports

#: public name -> submodule that defines it (loaded on first use: importing the package is cheap)
_LAZY = {
    "FeatureNotFoundError": "errors", "ImplausibleGeometryError": "errors", "LeverCutOffError": "errors", "ScaleError": "errors",
    "SEMError": "errors", "SEMWarning": "errors", "TipNotVisibleWarning": "errors",
    "SEMImage": "images", "from_array": "images", "load_image": "images", "write_tiff": "images",
    "Measurement": "measurement",
    "LeverShape": "mesh", "Silhouette": "mesh", "mesh_summary": "mesh", "shape_from_geometry": "mesh",
    "silhouettes": "mesh", "surface_mesh": "mesh", "visual_hull": "mesh", "write_stl": "mesh",
    "ProbeGeometry": "probe_geometry", "combine": "probe_geometry",
    "SideView": "side_view", "measure_side_view": "side_view",
    "LeverGeometry": "synthetic", "SyntheticImage": "synthetic", "render_side_view": "synthetic",
    "render_top_view": "synthetic",
    "TopView": "top_view", "measure_top_view": "top_view",
}

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)

__all__ = [
    "FeatureNotFoundError", "ImplausibleGeometryError", "LeverCutOffError", "ScaleError", "SEMError", "SEMWarning", "TipNotVisibleWarning",
    "SEMImage", "from_array", "load_image", "write_tiff", "Measurement",
    "LeverShape", "Silhouette", "mesh_summary", "shape_from_geometry", "silhouettes", "surface_mesh",
    "visual_hull", "write_stl", "ProbeGeometry", "combine", "SideView", "measure_side_view",
    "LeverGeometry", "SyntheticImage", "render_side_view", "render_top_view", "TopView", "measure_top_view",
]
