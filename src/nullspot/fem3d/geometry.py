"""3-D probe geometry and mesh: lever + tip inside an air box above a grounded sample plane.

Coordinates (the lever frame, µm inside the mesh): x along the lever from the clamp (x = 0, the
fixed face) to the free end (x = L), y across the width (centre line y = 0), z along the lever
normal, underside at z = 0, top face at z = t, tip apex at z ≈ −H. The lever is tilted by φ
above the sample, i.e. the grounded sample plane passes a small gap below the apex with normal
n = (−sin φ, 0, cos φ) in this frame — the gap grows towards the clamp as d(x) = H cos φ +
(x_c − x) sin φ, exactly as in the beam model (Eq. S4).

Built-in geometry (:func:`ProbeGeometry.from_probe`): a rectangular lever of thickness
t = (4 k L³ / (E w))^(1/3) (from k = E w t³ / (4 L³)) unless given, and a square pyramidal or a
conical tip of height H and half-angle α set back Δx from the free end, truncated at the apex to
a flat patch of half-width ``apex_radius`` on which the contact springs act. The tip may be
"rotated" (``tip_axis_tilt`` β: its sections are sheared so that the apex sits H tan β towards the
free end of the base centre, as on tips made to stand upright at the mounting tilt) and hollow
(``tip_wall``: a shell of that wall thickness, closed by the lever). The tip below the lever's
underside is its own region of the probe when ``split_tip`` (same material name, an interior face
``tipbase``), so a different tip material (:class:`~nullspot.fem3d.mechanics.Material`) changes on
element boundaries; :class:`~nullspot.fem3d.model.FEMModel` sets it when a tip material is given. By default only the
half y ≥ 0 is meshed (the probe, the drives and diagonal contact springs are mirror-symmetric in
y, so the bending response is exactly that of the full model; antisymmetric torsion/lateral modes,
which no symmetric drive excites, are dropped). An imported STL (µm, the convention of
:mod:`nullspot.sem.mesh`) is meshed as a full model.

The mesh has two materials, ``probe`` (elastic solid) and ``air`` (electrostatics), sharing the
probe surface. Probe boundary names: ``clamp`` (x = 0), ``lever`` (lever faces), ``cone`` (tip
flanks), ``apex`` (contact patch), ``sym`` (mirror plane y = 0, probe and air); air boundaries:
``sample`` (grounded plane), ``wall`` (chip plane x = 0) and ``outer``. Mesh density is one
parameter (``coarse`` | ``default`` | ``fine`` or a number, the scale of every local size), with
local refinement on the tip, the apex patch and the overhang.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..probe import Probe
from .errors import FEMGeometryError, FEMSolveError, require_ngsolve

#: Young's modulus of Si used by the paper's COMSOL model (Methods), Pa.
SI_YOUNG = 170e9
#: Poisson ratio of COMSOL's isotropic Si (the paper gives only E), 1.
SI_POISSON = 0.28
#: Density of Si, kg/m³.
SI_DENSITY = 2329.0

#: Named mesh densities → scale factor of every local mesh size (smaller = finer).
MESH_LEVELS: dict[str, float] = {"coarse": 2.0, "default": 1.0, "fine": 0.6}
#: Polynomial order of the potential that goes with each level (the field converges mainly in p).
FIELD_ORDERS: dict[str, int] = {"coarse": 2, "default": 3, "fine": 4}
#: Polynomial order of the displacement that goes with each level (order ≥ 3 avoids the shear
#: locking of the thin lever; the coarse level accepts it for speed).
MECH_ORDERS: dict[str, int] = {"coarse": 2, "default": 3, "fine": 3}


def mech_order_for(mesh: str | float) -> int:
    """The displacement's order for a mesh level (numbers: 2 above scale 1.5, else 3)."""
    if isinstance(mesh, str):
        mesh_scale(mesh)
        return MECH_ORDERS[mesh.strip().lower()]
    return 2 if mesh_scale(mesh) > 1.5 else 3


def field_order_for(mesh: str | float) -> int:
    """The potential's order for a mesh level (numbers: 2 above scale 1.5, 3 above 0.8, else 4)."""
    if isinstance(mesh, str):
        mesh_scale(mesh)
        return FIELD_ORDERS[mesh.strip().lower()]
    s = mesh_scale(mesh)
    return 2 if s > 1.5 else (3 if s > 0.8 else 4)

UM = 1e-6


def mesh_scale(mesh: str | float) -> float:
    """The size factor of a mesh level name or a positive number."""
    if isinstance(mesh, str):
        key = mesh.strip().lower()
        if key not in MESH_LEVELS:
            raise ParameterError(f"mesh must be one of {', '.join(MESH_LEVELS)} or a positive number, got {mesh!r}")
        return MESH_LEVELS[key]
    try:
        s = float(mesh)
    except (TypeError, ValueError):
        raise ParameterError(f"mesh must be a level name or a positive number, got {mesh!r}") from None
    if not (math.isfinite(s) and 0.2 <= s <= 5.0):
        raise ParameterError(f"mesh scale must lie in [0.2, 5], got {mesh!r}")
    return s


def lever_thickness(probe: Probe, young: float = SI_YOUNG) -> float:
    """t = (4 k L³ / (E w))^(1/3), m: the thickness that gives the probe's static k."""
    return (4.0 * probe.spring_constant * probe.length**3 / (young * probe.width)) ** (1.0 / 3.0)


@dataclass(frozen=True)
class ProbeGeometry:
    """Everything needed to build the 3-D model of one probe (SI units, angles in rad)."""

    length: float
    width: float
    thickness: float
    tip_height: float
    tip_setback: float
    tilt: float
    tip_shape: str = "pyramid"  # "pyramid" | "cone"
    tip_half_angle: float = math.radians(20.0)
    apex_radius: float = 0.3e-6
    apex_gap: float = 0.3e-6
    tip_axis_tilt: float = 0.0  # rad; > 0: apex towards the free end of the base centre
    tip_wall: float | None = None  # m; None: a solid tip
    split_tip: bool = False  # mesh the tip below the underside as its own region (for a tip material)
    air_margin: float = 40e-6
    symmetric: bool = True
    stl_path: str | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        for f in ("length", "width", "thickness", "tip_height", "apex_radius", "apex_gap", "air_margin"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise FEMGeometryError(f"{f} must be a positive length in m, got {v!r}")
        if not 0 <= self.tip_setback < self.length:
            raise FEMGeometryError(f"tip_setback must lie in [0, L), got {self.tip_setback!r} m")
        if not -math.radians(45) < self.tilt < math.radians(45):
            raise FEMGeometryError(f"tilt must lie in (−45°, 45°), got {math.degrees(self.tilt):.3g}°")
        if self.tip_shape not in ("pyramid", "cone"):
            raise FEMGeometryError(f"tip_shape must be 'pyramid' or 'cone', got {self.tip_shape!r}")
        if not math.radians(2) <= self.tip_half_angle <= math.radians(70):
            raise FEMGeometryError(f"tip half-angle must lie in [2°, 70°], got {math.degrees(self.tip_half_angle):.3g}°")
        if not -math.radians(30) < self.tip_axis_tilt < math.radians(30):
            raise FEMGeometryError(f"tip axis tilt must lie in (−30°, 30°), got {math.degrees(self.tip_axis_tilt):.3g}°")
        if abs(math.tan(self.tip_axis_tilt)) >= math.tan(self.tip_half_angle):
            raise FEMGeometryError(f"tip axis tilt {math.degrees(self.tip_axis_tilt):.3g}° must be below the half-angle "
                                   f"{math.degrees(self.tip_half_angle):.3g}° (the apex must lie above the base)")
        if self.tip_wall is not None:
            wall = self.tip_wall
            if not (isinstance(wall, (int, float)) and math.isfinite(wall) and wall > 0):
                raise FEMGeometryError(f"tip_wall must be a positive length in m or None (solid), got {wall!r}")
            if wall >= 0.3 * self.tip_height * math.tan(self.tip_half_angle):
                raise FEMGeometryError(f"tip_wall {wall * 1e6:.3g} µm must be below 0.3 × the tip's base half-width "
                                       f"{self.tip_height * math.tan(self.tip_half_angle) * 1e6:.3g} µm")
        if self.stl_path is None:
            base = self.tip_height * math.tan(self.tip_half_angle)
            if self.apex_radius >= 0.5 * base:
                raise FEMGeometryError(f"apex_radius {self.apex_radius * 1e6:.3g} µm must be below half the tip's base "
                                       f"half-width {base * 1e6:.3g} µm")
            if base > 0.5 * self.width * 0.999:
                raise FEMGeometryError(f"the tip base (half-width {base * 1e6:.3g} µm) is wider than the lever "
                                       f"(w/2 = {self.width * 5e5:.3g} µm); reduce the half-angle")
            if self.tip_setback + base > self.length:
                raise FEMGeometryError("the tip base extends past the clamp")

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_probe(cls, probe: Probe, *, thickness: float | None = None, young: float = SI_YOUNG,
                   **kwargs: Any) -> "ProbeGeometry":
        """Geometry of a :class:`~nullspot.Probe` (thickness from k, E and w unless given)."""
        t = lever_thickness(probe, young) if thickness is None else float(thickness)
        return cls(length=probe.length, width=probe.width, thickness=t, tip_height=probe.tip_height,
                   tip_setback=probe.tip_setback, tilt=probe.tilt, name=probe.name, **kwargs)

    @classmethod
    def from_stl(cls, path: str | Path, probe: Probe, **kwargs: Any) -> "ProbeGeometry":
        """An SEM-derived surface (µm, :mod:`nullspot.sem.mesh` convention) with tilt/H/Δx of ``probe``.

        The STL is meshed as given (full model, no mirror plane); ``probe`` supplies the tilt, the
        nominal dimensions used for the observables (L, x_c) and the mass/damping.
        """
        p = Path(path)
        if not p.is_file():
            raise FEMGeometryError(f"STL file {str(p)!r} not found")
        kwargs.setdefault("symmetric", False)
        geo = cls.from_probe(probe, stl_path=str(p), **kwargs)
        return geo

    def replace(self, **changes: Any) -> "ProbeGeometry":
        """A copy with some fields changed."""
        return replace(self, **changes)

    @property
    def contact_position(self) -> float:
        """x_c = L − Δx (m): where the tip apex sits along the lever."""
        return self.length - self.tip_setback

    @property
    def sample_normal(self) -> tuple[float, float, float]:
        """Unit normal of the sample plane in the lever frame."""
        return (-math.sin(self.tilt), 0.0, math.cos(self.tilt))

    def as_dict(self) -> dict:
        """The fields as a dict, angles also in degrees."""
        d = asdict(self)
        d["tilt_deg"] = math.degrees(self.tilt)
        d["tip_half_angle_deg"] = math.degrees(self.tip_half_angle)
        d["tip_axis_tilt_deg"] = math.degrees(self.tip_axis_tilt)
        return d

    # -- volumes (for the mass) -----------------------------------------------------------
    def lever_volume(self) -> float:
        """Volume of the rectangular lever L · w · t (m³), without the tip."""
        return self.length * self.width * self.thickness

    def tip_volume(self) -> float:
        """Volume of the tip below the lever's underside (a shear keeps it; a hollow tip less its cavity)."""
        a, H, r = math.tan(self.tip_half_angle), self.tip_height, self.apex_radius
        h_cut = r / a
        k = 4.0 if self.tip_shape == "pyramid" else math.pi
        v = k * a * a * (H**3 - h_cut**3) / 3
        if self.tip_wall is not None:
            hi = H - self.tip_wall / math.sin(self.tip_half_angle)  # the cavity: the tip offset inwards by the wall
            v -= k * a * a * max(hi, 0.0) ** 3 / 3
        return v


@dataclass
class Mesh3D:
    """The generated mesh plus what the solvers need to know about it."""

    mesh: Any  # ngsolve.Mesh, lengths in µm
    geometry: ProbeGeometry
    scale: float
    apex_z_um: float
    apex_area_um2: float  # area of the contact patch in the (half) model
    sizes_um: dict
    n_elements: int
    n_probe_elements: int
    seconds: float

    @property
    def mirror_factor(self) -> float:
        """Forces integrated on the half model × this = forces on the whole probe."""
        return 2.0 if self.geometry.symmetric else 1.0

    def summary(self) -> dict:
        return {"n_elements": self.n_elements, "n_probe_elements": self.n_probe_elements,
                "scale": self.scale, "sizes_um": self.sizes_um, "symmetric_half_model": self.geometry.symmetric,
                "mesh_seconds": self.seconds}


def _section_wire(occ, shape: str, cx: float, hw: float, z: float):
    """A horizontal section of the tip at height z: a square of half-width hw or a circle of radius hw."""
    P = occ.Pnt
    if shape == "cone":
        return occ.Wire([occ.Circle(P(cx, 0, z), occ.Z, hw)])
    ps = [P(cx - hw, -hw, z), P(cx + hw, -hw, z), P(cx + hw, hw, z), P(cx - hw, hw, z)]
    return occ.Wire([occ.Segment(ps[i], ps[(i + 1) % 4]) for i in range(4)])


def _tip_solid(occ, g: ProbeGeometry, z_top: float, z_apex: float, r_apex: float):
    """The (sheared) pyramid/cone between the apex patch at z_apex and the section at z_top (µm)."""
    a = math.tan(g.tip_half_angle)
    xc = g.contact_position * 1e6
    shift = math.tan(g.tip_axis_tilt)  # centre(z) = x_c − (z − z_apex) tan β

    def wire(z, hw):
        return _section_wire(occ, g.tip_shape, xc - (z - z_apex) * shift, hw, z)

    return occ.ThruSections([wire(z_top, r_apex + (z_top - z_apex) * a), wire(z_apex, r_apex)], True)


def _parametric_probe(occ, g: ProbeGeometry, sizes):
    u = 1e6
    L, w, t, H = g.length * u, g.width * u, g.thickness * u, g.tip_height * u
    a = math.tan(g.tip_half_angle)
    r = g.apex_radius * u
    za = -H + r / a  # the truncated apex sits a hair above −H
    lever = occ.Box(occ.Pnt(0, -w / 2, 0), occ.Pnt(L, w / 2, t))
    # fused: the tip is extended to mid-thickness so that it merges with the lever; split: it ends
    # at the underside and is glued there (an interior face ``tipbase`` of the probe)
    z_top = 0.0 if g.split_tip else t / 2
    tip = _tip_solid(occ, g, z_top, za, r)
    if g.tip_wall is not None:
        wall = g.tip_wall * u
        dz = wall / math.sin(g.tip_half_angle)  # the inner flanks are the outer ones moved in by the wall
        tip = tip - _tip_solid(occ, g, 0.0, za + dz, max(r, 1e-3))
    if g.symmetric:
        half = occ.Box(occ.Pnt(-1, 0, za - 1), occ.Pnt(L + 1, w, t + 1))
        lever, tip = lever * half, tip * half
    if not g.split_tip:
        return lever + tip, za, _patch_area(g, r)
    for f in tip.faces:
        if abs(f.center.z) < 1e-6 * t:
            f.name = "tipbase"
    return occ.Glue([lever, tip]), za, _patch_area(g, r)


def _patch_area(g: ProbeGeometry, r: float) -> float:
    full = 4 * r * r if g.tip_shape == "pyramid" else math.pi * r * r
    return full / 2 if g.symmetric else full


def _stl_probe(occ, g: ProbeGeometry):
    """An OCC solid sewn from the STL's triangles (µm)."""
    import numpy as np

    tris = read_stl(g.stl_path)
    if len(tris) > 20000:
        raise FEMGeometryError(f"the STL has {len(tris)} triangles; the OCC import handles ≤ 20000 — "
                               "decimate it first (e.g. trimesh.simplify_quadric_decimation)")
    P = occ.Pnt
    faces = []
    for tri in tris:
        a, b, c = (P(*map(float, v)) for v in tri)
        if np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0])) < 1e-12:
            continue
        faces.append(occ.Face(occ.Wire([occ.Segment(a, b), occ.Segment(b, c), occ.Segment(c, a)])))
    try:
        shell = occ.Sew(faces)
        solid = occ.Solid(shell)
    except Exception as exc:  # OCC raises its own types
        raise FEMGeometryError(f"the STL {g.stl_path!r} is not a closed surface that OpenCascade can sew: {exc}") from None
    # an SEM surface ends in a sharp apex: cut it flat a height δ above the lowest point so that the
    # contact patch (the new bottom face) has about the apex radius, δ = r / tan α
    z0 = float(tris[..., 2].min())
    delta = g.apex_radius * 1e6 / math.tan(g.tip_half_angle)
    lo = tris.min(axis=(0, 1)) - 10.0
    hi = tris.max(axis=(0, 1)) + 10.0
    cut = occ.Box(occ.Pnt(lo[0], lo[1], z0 - 10.0), occ.Pnt(hi[0], hi[1], z0 + delta))
    solid = solid - cut
    if g.symmetric:
        solid = solid * occ.Box(occ.Pnt(lo[0], 0.0, lo[2]), occ.Pnt(hi[0], hi[1], hi[2]))
    return solid, z0 + delta, None


def read_stl(path: str | Path):
    """Triangles of an ASCII or binary STL as an (n, 3, 3) float array (file units)."""
    import numpy as np

    data = Path(path).read_bytes()
    if data[:5].lower() == b"solid" and b"facet" in data[:400]:
        vals = [line.split()[1:] for line in data.decode("ascii", "replace").splitlines()
                if line.strip().startswith("vertex")]
        arr = np.array(vals, float).reshape(-1, 3, 3)
    else:
        if len(data) < 84:
            raise FEMGeometryError(f"{str(path)!r} is not an STL file")
        n = int.from_bytes(data[80:84], "little")
        rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        if len(data) < 84 + n * rec.itemsize:
            raise FEMGeometryError(f"{str(path)!r} is a truncated binary STL")
        arr = np.frombuffer(data, rec, count=n, offset=84)["v"].astype(float)
    if arr.size == 0:
        raise FEMGeometryError(f"{str(path)!r} contains no triangles")
    return arr


def _flat_in_y(face, tol: float) -> bool:
    lo, hi = face.bounding_box
    return abs(hi[1]) < tol and abs(lo[1]) < tol


def build_mesh(g: ProbeGeometry, mesh: str | float = "default") -> Mesh3D:
    """Mesh the probe and the air box around it (NGSolve mesh in µm)."""
    import time

    ngs = require_ngsolve()
    import netgen.occ as occ

    t0 = time.perf_counter()
    s = mesh_scale(mesh)
    u = 1e6
    L, w, t, H, xc = g.length * u, g.width * u, g.thickness * u, g.tip_height * u, g.contact_position * u
    sizes = {
        "lever": s * 2.0 * t,
        "overhang": s * 1.0 * t,
        "tip": s * max(H / 5.0, 0.5),
        "apex": s * max(g.apex_radius * u, 0.01),
        "air": s * 40.0,
    }
    if g.stl_path is None:
        probe, za, patch = _parametric_probe(occ, g, sizes)
    else:
        probe, za, patch = _stl_probe(occ, g)
    # name the probe faces by position
    for f in probe.faces:
        c = f.center
        if f.name == "tipbase":
            continue
        f.name = "lever"
        f.maxh = sizes["lever"]
        if abs(c.x) < 1e-6 * L:
            f.name = "clamp"
        elif g.symmetric and abs(c.y) < 1e-9 * w and _flat_in_y(f, 1e-3 * t):
            f.name = "sym"
        elif c.z < -1e-3 * t:
            f.name = "cone"
            f.maxh = sizes["tip"]
        if c.x > xc - 0.5 * t and f.name == "lever":
            f.maxh = sizes["overhang"]
    apex_face = probe.faces.Min(occ.Z)
    apex_face.name = "apex"
    apex_face.maxh = sizes["apex"]
    if g.stl_path is not None or g.tip_shape == "cone":
        patch = float(apex_face.mass)
    probe.mat("probe")
    # air: a box aligned with the sample, its bottom face a gap below the apex, cut at the chip
    gap = g.apex_gap * u
    m = g.air_margin * u
    rise = L * math.sin(abs(g.tilt)) + H + t
    y0 = 0.0 if g.symmetric else -(w / 2 + m)
    box = occ.Box(occ.Pnt(xc - L * 1.2 - m, y0, za - gap), occ.Pnt(xc + g.tip_setback * u + m, w / 2 + m, za + rise + m))
    box.faces.name = "outer"
    box.faces.Min(occ.Z).name = "sample"
    if g.symmetric:
        box.faces.Min(occ.Y).name = "sym"
    box = box.Rotate(occ.Axis(occ.Pnt(xc, 0, za), occ.Y), -math.degrees(g.tilt))
    chip = occ.Box(occ.Pnt(0, y0 - 1, za - L - m), occ.Pnt(3 * L, w / 2 + m + 1, za + 3 * L))
    chip.faces.Min(occ.X).name = "wall"
    air = box * chip
    air = air - probe
    air.mat("air")
    for f in air.faces:
        if f.name not in ("outer", "sample", "sym", "wall"):
            pass
    air.faces.maxh = sizes["air"]
    shape = occ.Glue([air, probe])
    try:
        ngmesh = occ.OCCGeometry(shape).GenerateMesh(maxh=sizes["air"], grading=0.3)
    except Exception as exc:
        raise FEMSolveError(f"Netgen could not mesh the probe at mesh scale {s:g}: {exc}") from None
    msh = ngs.Mesh(ngmesh)
    mats = set(msh.GetMaterials())
    if mats != {"probe", "air"}:
        raise FEMSolveError(f"mesh has materials {sorted(mats)}, expected probe and air")
    bnds = set(msh.GetBoundaries())
    for need in ("clamp", "apex", "sample"):
        if need not in bnds:
            raise FEMSolveError(f"mesh lacks the {need!r} boundary (found {sorted(bnds)})")
    n_probe = sum(1 for el in msh.Elements(ngs.VOL) if el.mat == "probe")
    # the springs are spread over the meshed patch: its area on the mesh (a curved rim is faceted)
    patch = float(ngs.Integrate(1.0, msh, ngs.BND, definedon=msh.Boundaries("apex")))
    return Mesh3D(mesh=msh, geometry=g, scale=s, apex_z_um=za, apex_area_um2=patch, sizes_um=sizes,
                  n_elements=msh.ne, n_probe_elements=n_probe, seconds=time.perf_counter() - t0)
