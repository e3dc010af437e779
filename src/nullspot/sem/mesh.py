"""Three views → a closed surface mesh (lever + tip) as STL, for a 3-D finite-element model.

The surface is the *visual hull* of three orthogonal silhouettes — top (x, y), side (x, z) and
front (y, z) — the largest solid whose projections are those silhouettes, as built from three
SEM images in the paper (Methods, "Finite element model"). Each silhouette is turned into a
signed distance field (scipy's exact Euclidean distance transform), the solid's field is the
minimum of the three, and :func:`skimage.measure.marching_cubes` extracts its zero level set: a
closed, consistently oriented triangle surface with flat faces where the silhouettes are flat.

Coordinates in µm: x along the lever from the clamp (x = 0, the fixed face) to the free end,
y across the width (lever axis at y = 0), z up, lever underside at z = 0, top face at z = t, tip
apex at z = −H. Silhouettes can come from measured geometry (:func:`silhouettes_from_geometry`)
or from any masks of the user's own (:class:`Silhouette`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SEMError


@dataclass(frozen=True)
class Silhouette:
    """A binary silhouette on a regular grid: ``mask[i, j]`` at (a0 + i·step, b0 + j·step) µm."""

    mask: np.ndarray
    origin: tuple[float, float]
    step: float

    def signed_distance(self) -> np.ndarray:
        """Signed distance (µm, > 0 inside) to the silhouette's edge on its pixel grid."""
        from scipy.ndimage import distance_transform_edt

        m = np.asarray(self.mask, bool)
        if not m.any():
            raise SEMError("a silhouette for the mesh is empty")
        return (distance_transform_edt(m) - distance_transform_edt(~m)) * self.step

    def sample(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Signed distance (µm, > 0 inside) at coordinates a (axis 0) and b (axis 1)."""
        from scipy.ndimage import map_coordinates

        sd = self.signed_distance()
        ia = (np.asarray(a) - self.origin[0]) / self.step
        ib = (np.asarray(b) - self.origin[1]) / self.step
        return map_coordinates(sd, [ia, ib], order=1, mode="constant", cval=-1e3)


@dataclass(frozen=True)
class LeverShape:
    """Geometry the mesh is built from (µm, degrees)."""

    length: float
    width: float
    thickness: float
    tip_height: float
    tip_setback: float
    tip_half_angle_deg: float
    front_half_angle_deg: float | None = None
    tip_axis_tilt_deg: float = 0.0
    tip_lateral_offset: float = 0.0
    end_taper: float = 0.0
    end_width: float | None = None

    def analytic_volume(self) -> float:
        """Volume of the visual hull: top-outline area × t plus the tip (two linear flank pairs)."""
        taper = self.end_taper
        ew = self.width if self.end_width is None else self.end_width
        area = self.width * (self.length - taper) + 0.5 * (self.width + ew) * taper
        a_s = math.radians(self.tip_half_angle_deg)
        a_f = math.radians(self.front_half_angle_deg if self.front_half_angle_deg is not None else self.tip_half_angle_deg)
        tip = 4.0 * math.tan(a_s) * math.tan(a_f) * self.tip_height**3 / 3.0
        return area * self.thickness + tip


def shape_from_geometry(geom: Any, *, thickness_um: float | None = None,
                        tip_half_angle_deg: float | None = None) -> LeverShape:
    """A :class:`LeverShape` from a :class:`~nullspot.sem.probe_geometry.ProbeGeometry`.

    Thickness and tip half-angle come from the side view; without one they must be given.
    """
    t = thickness_um if thickness_um is not None else (geom.thickness.value if geom.thickness else None)
    a = tip_half_angle_deg if tip_half_angle_deg is not None else (geom.tip_half_angle.value if geom.tip_half_angle else None)
    if t is None or a is None:
        raise SEMError("the mesh needs the lever thickness and tip half-angle: give a side view "
                       "that resolves them, or thickness_um= and tip_half_angle_deg=")
    top = geom.top
    taper = top.end_taper_length.value if top.end_shape != "rectangle" else 0.0
    return LeverShape(
        length=geom.length.value, width=geom.width.value, thickness=t, tip_height=geom.tip_height.value,
        tip_setback=geom.tip_setback.value, tip_half_angle_deg=a,
        tip_axis_tilt_deg=geom.side.tip_axis_tilt.value if geom.side is not None else 0.0,
        tip_lateral_offset=top.tip_lateral_offset.value if top.tip_lateral_offset is not None else 0.0,
        end_taper=taper, end_width=top.end_width.value if top.end_shape != "rectangle" else None,
    )


def silhouettes(shape: LeverShape, step: float = 0.1) -> tuple[Silhouette, Silhouette, Silhouette]:
    """Top (x, y), side (x, z) and front (y, z) silhouettes of a lever with its tip."""
    s = shape
    pad = 2.0
    xs = np.arange(-pad, s.length + pad, step)
    ys = np.arange(-s.width / 2 - pad, s.width / 2 + pad, step)
    zs = np.arange(-s.tip_height - pad, s.thickness + pad, step)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    ew = s.width if s.end_width is None else s.end_width
    u0 = s.length - s.end_taper
    frac = np.clip((X - u0) / s.end_taper, 0, 1) if s.end_taper > 0 else np.zeros_like(X)
    hw = s.width / 2 + (ew / 2 - s.width / 2) * frac
    top = (X >= 0) & (X <= s.length) & (np.abs(Y) <= hw)
    xa = s.length - s.tip_setback
    ts = math.radians(s.tip_axis_tilt_deg)
    a = math.radians(s.tip_half_angle_deg)
    af = math.radians(s.front_half_angle_deg if s.front_half_angle_deg is not None else s.tip_half_angle_deg)
    X2, Z = np.meshgrid(xs, zs, indexing="ij")
    depth = -Z  # below the underside
    # side: flanks at tilt ± half-angle from the vertical through the apex
    dxa = X2 - xa
    h = s.tip_height - depth  # height above the apex
    side_tip = (depth >= 0) & (h >= 0) & (dxa >= h * math.tan(ts - a) ) & (dxa <= h * math.tan(ts + a))
    side = ((X2 >= 0) & (X2 <= s.length) & (Z >= 0) & (Z <= s.thickness)) | side_tip
    Y3, Z3 = np.meshgrid(ys, zs, indexing="ij")
    h3 = s.tip_height + Z3
    front_tip = (Z3 <= 0) & (h3 >= 0) & (np.abs(Y3 - s.tip_lateral_offset) <= h3 * math.tan(af))
    front = ((np.abs(Y3) <= s.width / 2) & (Z3 >= 0) & (Z3 <= s.thickness)) | front_tip
    return (Silhouette(top, (xs[0], ys[0]), step), Silhouette(side, (xs[0], zs[0]), step),
            Silhouette(front, (ys[0], zs[0]), step))


def visual_hull(top: Silhouette, side: Silhouette, front: Silhouette, voxel_um: float = 0.25,
                x_voxel_um: float | None = None):
    """Closed triangle surface (:class:`trimesh.Trimesh`, µm) of the three silhouettes' hull."""
    import trimesh
    from skimage.measure import marching_cubes

    dx = x_voxel_um or 2.0 * voxel_um
    lo = [top.origin[0], top.origin[1], side.origin[1]]
    hi = [top.origin[0] + top.mask.shape[0] * top.step, top.origin[1] + top.mask.shape[1] * top.step,
          side.origin[1] + side.mask.shape[1] * side.step]
    xs = np.arange(lo[0], hi[0], dx)
    ys = np.arange(lo[1], hi[1], voxel_um)
    zs = np.arange(lo[2], hi[2], voxel_um)
    st = top.sample(*np.meshgrid(xs, ys, indexing="ij"))
    ss = side.sample(*np.meshgrid(xs, zs, indexing="ij"))
    sf = front.sample(*np.meshgrid(ys, zs, indexing="ij"))
    field = np.minimum(np.minimum(st[:, :, None], ss[:, None, :]), sf[None, :, :]).astype(np.float32)
    field = np.pad(field, 1, constant_values=-1.0)
    # a level a hair off zero keeps grid points from lying exactly on the surface (which would
    # give degenerate, non-manifold triangles once duplicate vertices are merged)
    verts, faces, _, _ = marching_cubes(field, 1.234e-4, spacing=(dx, voxel_um, voxel_um))
    verts += np.array([xs[0] - dx, ys[0] - voxel_um, zs[0] - voxel_um])
    mesh = trimesh.Trimesh(verts, faces, process=True)
    trimesh.repair.fix_normals(mesh)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def surface_mesh(shape: LeverShape, voxel_um: float = 0.25):
    """The lever + tip surface of a :class:`LeverShape` (closed, outward normals, µm)."""
    step = min(0.1, voxel_um / 2)
    return visual_hull(*silhouettes(shape, step), voxel_um=voxel_um)


def write_stl(mesh: Any, path: str | Path) -> Path:
    """Write a binary STL (units: µm)."""
    p = Path(path)
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        raise SEMError("the surface mesh is not closed and consistently oriented; not writing STL")
    mesh.export(p, file_type="stl")
    return p


def mesh_summary(mesh: Any) -> dict[str, Any]:
    """Volume (µm³), watertightness, winding consistency, face count and bounds of a surface mesh."""
    lo, hi = mesh.bounds
    return dict(
        volume_um3=float(mesh.volume), watertight=bool(mesh.is_watertight),
        winding_consistent=bool(mesh.is_winding_consistent), n_faces=int(len(mesh.faces)),
        bounds_um=[list(map(float, lo)), list(map(float, hi))],
    )
