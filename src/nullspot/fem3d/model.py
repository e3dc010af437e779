"""The 3-D electromechanical probe model: geometry → mesh → field → mechanics per k* → observables.

:class:`FEMModel` builds what does not depend on the contact (mesh, electrostatic field) once;
:meth:`FEMModel.contact` assembles the mechanics for one contact (k*), computes the contact modes
and a Ritz reduced model, and returns a :class:`ContactSolution` whose :meth:`~ContactSolution.solve`
gives the forced response in the beam solver's ``xarray`` layout and whose
:meth:`~ContactSolution.operating_points` gives f_CR, D-NS, S-NS, D-ESBS, S-ESBS and the rebound.
"""

from __future__ import annotations

import math
import resource
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..drive import Drive
from ..errors import ParameterError
from ..probe import Probe
from ..resonance import Resonance
from .electrostatics import FieldSolution, solve_field, traction_loads
from .errors import FEMSolveError, require_ngsolve
from .geometry import Mesh3D, ProbeGeometry, build_mesh, field_order_for, mech_order_for
from .mechanics import (ContactSprings, Material, MechanicalSystem, RitzBasis, assemble,
                        reduced_response, ritz_basis)
from .observables import (DISPLACEMENT_WINDOW, QUASISTATIC_HZ, SLOPE_WINDOW, OperatingPoints,
                          find_null, rebound)

#: Samples along the lever (the beam's Table S1 grid has 600 intervals; we take twice as many).
GRID_INTERVALS = 1200


def peak_memory_mb() -> float:
    """Peak resident memory of this process so far, MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class FEMModel:
    """Mesh and electrostatic field of one probe; mechanics on demand per contact.

    - ``probe``: the :class:`~nullspot.Probe` (L, w, H, Δx, φ, k, mass/free resonance, g).
    - ``geometry``: a :class:`~nullspot.fem3d.geometry.ProbeGeometry` (default: from ``probe``).
    - ``mesh``: ``coarse`` | ``default`` | ``fine`` or a size factor.
    - ``material``: E, ν, ρ (default Si, 170 GPa, ν = 0.28, ρ from the beam's lever mass).
    - ``tip_material``: E, ν, ρ of the tip below the lever (default: ``material``).
    - ``order``: polynomial order of the displacement (default by level: coarse 2, else 3).
    - ``field_order``: polynomial order of the potential (default by level: 2, 3, 4).
    - ``field``: ``3d`` (Laplace in the air box) or ``parallel-plate`` (the beam's Eq. S4 load).
    """

    def __init__(self, probe: Probe, *, geometry: ProbeGeometry | None = None, mesh: str | float = "default",
                 material: Material | None = None, order: int | None = None, field: str = "3d", field_order: int | None = None,
                 n_modes: int = 8, tip_material: Material | None = None) -> None:
        require_ngsolve()
        if not isinstance(probe, Probe):
            raise ParameterError("probe must be a nullspot.Probe")
        order = mech_order_for(mesh) if order is None else order
        if int(order) < 2 or int(order) > 5:
            raise ParameterError(f"order must lie in 2..5, got {order!r}")
        if int(n_modes) < 2 or int(n_modes) > 40:
            raise ParameterError(f"n_modes must lie in 2..40, got {n_modes!r}")
        t0 = time.perf_counter()
        self.probe = probe
        self.geometry = geometry if geometry is not None else ProbeGeometry.from_probe(probe)
        if tip_material is not None and self.geometry.stl_path is None and not self.geometry.split_tip:
            self.geometry = self.geometry.replace(split_tip=True)  # the tip's own region for its material
        self.material = material if material is not None else Material()
        self.tip_material = tip_material
        self.order = int(order)
        self.n_modes = int(n_modes)
        self.mesh_level = mesh
        self.m3d: Mesh3D = build_mesh(self.geometry, mesh)
        self.field_order = field_order_for(mesh) if field_order is None else int(field_order)
        self.field: FieldSolution = solve_field(self.m3d, self.field_order, field)
        self.seconds = time.perf_counter() - t0

    def contact(self, springs: ContactSprings | float) -> "ContactSolution":
        """Mechanics for one contact: ``k*`` (isotropic, N/m) or explicit :class:`ContactSprings`."""
        if not isinstance(springs, ContactSprings):
            k = float(springs)
            if not (math.isfinite(k) and 0 <= k <= 1e9):
                raise ParameterError(f"k* must lie in [0, 1e9] N/m, got {springs!r}")
            springs = ContactSprings.isotropic(k)
        return ContactSolution(self, springs)

    def info(self) -> dict:
        """Mesh level, degrees of freedom, field-model summary and tip geometry of the model."""
        g = self.geometry
        return {
            "mesh": self.mesh_level if isinstance(self.mesh_level, str) else float(self.mesh_level),
            **self.m3d.summary(),
            "electrostatic_dofs": self.field.n_dofs,
            "field": self.field.summary(),
            "thickness_um": g.thickness * 1e6,
            "tip_shape": g.tip_shape,
            "tip_half_angle_deg": math.degrees(g.tip_half_angle),
            "apex_radius_um": g.apex_radius * 1e6,
            "apex_gap_um": g.apex_gap * 1e6,
            "young_pa": self.material.young,
            "poisson": self.material.poisson,
            "tip_young_pa": (self.tip_material or self.material).young,
            "tip_axis_tilt_deg": math.degrees(g.tip_axis_tilt),
            "tip_wall_um": None if g.tip_wall is None else g.tip_wall * 1e6,
            "order": self.order,
            "field_order": self.field_order,
        }


class ContactSolution:
    """Assembled mechanics and the Ritz model of one contact."""

    def __init__(self, model: FEMModel, springs: ContactSprings) -> None:
        t0 = time.perf_counter()
        self.model = model
        self.springs = springs
        self.system: MechanicalSystem = assemble(model.m3d, model.probe, springs, model.material, model.order,
                                                 model.tip_material)
        es = traction_loads(model.field, self.system)
        self.ritz: RitzBasis = ritz_basis(self.system, model.n_modes, es)
        self._setup_observation()
        self._res: Resonance | None = None
        self._piezo: tuple | None = None  # (z at f_CR, D-NS, S-NS): the same with the cone field on or off
        self.seconds = time.perf_counter() - t0

    # -- observation along the top centre line -----------------------------------------------
    def _setup_observation(self) -> None:
        from ngsolve import CoefficientFunction, GridFunction, grad

        g = self.model.geometry
        self.x_over_l = np.unique(np.concatenate([np.linspace(0, 1, GRID_INTERVALS + 1), DISPLACEMENT_WINDOW,
                                                  SLOPE_WINDOW, [g.contact_position / g.length]]))
        mesh = self.model.m3d.mesh
        self._probe_el = np.array([el.mat == "probe" for el in mesh.Elements()], bool)
        self._gfs = []
        self._cfs = []
        fes = self.system.fes
        free = self.system.free
        for j in range(self.ritz.V.shape[1]):
            gf = GridFunction(fes)
            a = gf.vec.FV().NumPy()
            a[:] = 0.0
            a[free] = self.ritz.V[:, j]
            self._gfs.append(gf)
            self._cfs.append(CoefficientFunction((gf[2], grad(gf)[2, 0])))
        self.Z, self.S = self._observe(self.x_over_l)

    def _observe(self, x_over_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.model.geometry
        mesh = self.model.m3d.mesh
        L, t, w = g.length * 1e6, g.thickness * 1e6, g.width * 1e6
        xs = np.clip(np.asarray(x_over_l, float) * L, 1e-6 * L, L * (1 - 1e-6))
        ys = np.full_like(xs, 1e-3 * w)
        # the point search has a tolerance: a point a hair inside the top face can be attributed to
        # the air element above it, where the probe's displacement is zero — step inside until every
        # point lies in a probe element (the through-thickness change of u_z is O(ν t ε))
        zs = np.full_like(xs, t * (1 - 1e-3))
        x_mid = 0.5 * L
        for depth in (1e-3, 1e-2, 3e-2, 1e-1, 2e-1):
            ok = self._located(xs, ys, zs)
            if np.all(ok):
                break
            zs = np.where(ok, zs, t * (1 - depth))
            ys = np.where(ok, ys, depth * w)
            xs = np.where(ok, xs, xs + np.sign(x_mid - xs) * depth * t)
        if not np.all(self._located(xs, ys, zs)):
            raise FEMSolveError("could not locate the lever's top centre line in the probe mesh")
        pts = mesh(xs, ys, zs)
        Z = np.empty((xs.size, len(self._cfs)))
        S = np.empty_like(Z)
        for j, cf in enumerate(self._cfs):
            vals = np.asarray(cf(pts)).reshape(xs.size, 2)
            Z[:, j], S[:, j] = vals[:, 0], vals[:, 1]
        return Z, S

    def _located(self, xs, ys, zs) -> np.ndarray:
        pts = self.model.m3d.mesh(xs, ys, zs)
        nr = np.asarray(pts["nr"])
        return (nr >= 0) & self._probe_el[np.maximum(nr, 0)]

    # -- forced response --------------------------------------------------------------------------
    def _load(self, drive: Drive, cone_field: bool) -> tuple[np.ndarray, np.ndarray]:
        if drive.sample_lateral or drive.tip_force or drive.base_displacement:
            raise ParameterError("fem3d supports the piezo (sample_normal) and body-electrostatic channels only")
        red = self.ritz.loads
        d_um = drive.sample_normal * 1e6
        f = d_um * red["piezo_k"]
        fc = d_um * red["piezo_c"]
        es = drive.electrostatic_product
        if es:
            parts = ("es_body", "es_overhang") + (("es_cone",) if cone_field else ())
            f = f + es * sum(red[p] for p in parts)
        return f, fc

    def reduced(self, freqs_hz, drive: Drive, cone_field: bool = True) -> np.ndarray:
        """Reduced (Ritz) coordinates (n_freq, m) of the response at ``freqs_hz`` to ``drive``, cone field on or off."""
        f, fc = self._load(drive, cone_field)
        return reduced_response(self.ritz, self.model.probe.air_damping, 2 * np.pi * np.atleast_1d(freqs_hz), f, fc)

    def solve(self, freqs_hz, drive: Drive | None = None, x: np.ndarray | None = None, *,
              cone_field: bool = True):
        """Forced response z, dz_dx (complex, SI) on (frequency, x) — the beam solver's layout."""
        import xarray as xr

        drive = Drive.piezo(3e-12) if drive is None else drive
        if drive.is_zero:
            raise ParameterError("the drive is zero in every channel; set at least one amplitude")
        f = np.atleast_1d(np.asarray(freqs_hz, float))
        if f.ndim != 1 or np.any(~np.isfinite(f)) or np.any(f <= 0):
            raise ParameterError("frequencies must be a 1-D array of positive Hz")
        L = self.model.probe.length
        if x is None:
            xl = self.x_over_l
            Z, S = self.Z, self.S
        else:
            xm = np.atleast_1d(np.asarray(x, float))
            if xm.ndim != 1 or np.any(xm < 0) or np.any(xm > L * (1 + 1e-12)):
                raise ParameterError(f"positions x must lie on the lever, 0 ≤ x ≤ L = {L:g} m")
            xl = xm / L
            Z, S = self._observe(xl)
        q = self.reduced(f, drive, cone_field)  # (F, m)
        z = (q @ Z.T) * 1e-6  # µm -> m
        s = q @ S.T
        ds = xr.Dataset(
            {"z": (("frequency", "x"), z, {"units": "m", "long_name": "displacement z (top surface, centre line)"}),
             "dz_dx": (("frequency", "x"), s, {"units": "1", "long_name": "slope z′"})},
            coords={"frequency": ("frequency", f, {"units": "Hz"}),
                    "x": ("x", xl * L, {"units": "m", "long_name": "position along the lever from the clamp"}),
                    "x_over_l": ("x", xl, {"units": "1"})},
        )
        ds.attrs.update(self.attrs(drive, cone_field))
        return ds

    def attrs(self, drive: Drive | None = None, cone_field: bool = True) -> dict:
        """Provenance attributes (model, field model, geometry, k*, drive) for a Dataset of this solution."""
        import dataclasses

        info = self.model.info()
        a: dict[str, Any] = {"model": "fem3d", "field_model": self.model.field.model, "cone_field": int(cone_field),
                             "contact_position_m": self.model.geometry.contact_position,
                             "n_dofs": self.system.n_dofs, "electrostatic_dofs": self.model.field.n_dofs,
                             "n_elements": info["n_elements"], "n_probe_elements": info["n_probe_elements"],
                             "mesh_scale": info["scale"], "mesh": str(info["mesh"]), "order": self.model.order,
                             "density_kg_m3": self.system.density, "density_source": self.system.density_source,
                             "young_pa": self.model.material.young, "poisson": self.model.material.poisson,
                             "thickness_m": self.model.geometry.thickness}
        for k, v in info["sizes_um"].items():
            a[f"mesh_h_{k}_um"] = v
        for fld in dataclasses.fields(self.springs):
            a[f"contact_{fld.name}"] = getattr(self.springs, fld.name)
        for fld in dataclasses.fields(self.model.probe):
            v = getattr(self.model.probe, fld.name)
            if v is not None:
                a[f"probe_{fld.name}"] = v
        if drive is not None:
            for fld in dataclasses.fields(drive):
                a[f"drive_{fld.name}"] = getattr(drive, fld.name)
        return a

    # -- resonance ----------------------------------------------------------------------------------
    def _mid(self, q: np.ndarray) -> np.ndarray:
        j = int(np.argmin(np.abs(self.x_over_l - 0.5)))
        return q @ self.Z[j]

    def resonance(self) -> Resonance:
        """First contact resonance: peak of the piezo-driven |z(L/2)| near the first coupled mode."""
        if self._res is not None:
            return self._res
        from scipy.optimize import minimize_scalar

        rb = self.ritz
        freqs = rb.eigenfrequencies_hz
        drive = Drive.piezo(1e-6)
        f_load, fc_load = self._load(drive, False)
        if not np.any(f_load) and not np.any(fc_load):
            raise FEMSolveError("the piezo drive does not couple to the lever (k* = 0); no contact resonance")
        j = int(np.argmin(np.abs(self.x_over_l - 0.5)))
        # static modal contribution of each mode to z(L/2): φ_i(L/2) φ_iᵀ f / ω_i²
        w = 2 * np.pi * freqs
        part = np.abs(self.Z[j, :rb.n_modes] * (f_load[:rb.n_modes] + 1j * w * fc_load[:rb.n_modes])) / w**2
        ok = np.nonzero(part > 1e-2 * part.max())[0]
        if ok.size == 0:
            raise FEMSolveError("no contact mode couples to the piezo drive")
        i = int(ok[0])
        f0 = float(freqs[i])
        fstar = self._complex_frequency(f0)
        half = max(4 * abs(fstar.imag), 1e-3 * f0)
        lo, hi = max(0.5 * f0, fstar.real - half), min(1.5 * f0, fstar.real + half)
        grid = np.linspace(lo, hi, 401)
        amp = np.abs(self._mid(self.reduced(grid, drive)))
        k = int(np.argmax(amp))
        a_, b_ = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        r = minimize_scalar(lambda ff: -abs(self._mid(self.reduced([ff], drive))[0]), bounds=(a_, b_),
                            method="bounded", options={"xatol": 1e-9 * f0})
        q = abs(fstar) / (2 * fstar.imag) if fstar.imag > 0 else math.inf
        self._res = Resonance(frequency=float(r.x), undamped_frequency=f0, q_factor=float(q),
                              complex_frequency=complex(fstar))
        return self._res

    def _complex_frequency(self, f0: float) -> complex:
        import scipy.linalg as sla

        rb = self.ritz
        m = rb.Kr.shape[0]
        g = self.model.probe.air_damping
        ws = 2 * np.pi * f0  # scale: the static-correction vectors make the raw spectrum span ~1e6
        K, D, M = rb.Kr / ws**2, (rb.Cr + g * rb.Mr) / ws, rb.Mr
        A = np.block([[np.zeros((m, m)), np.eye(m)], [-K, -D]])
        B = np.block([[np.eye(m), np.zeros((m, m))], [np.zeros((m, m)), M]])
        lam, vecs = sla.eig(A, B)
        w = -1j * lam  # e^{iωt}: λ = iω
        ok = np.isfinite(w) & (w.real > 0)
        if not ok.any():
            return complex(f0, 0.0)
        idx = np.nonzero(ok)[0]
        k = int(idx[np.argmin(np.abs(w[idx] - 1.0))])
        om, v = complex(w[k]), vecs[:m, k]
        # polish on T(ω) = K + iωD − ω²M (complex symmetric): scalar quadratic vᵀT(ω)v = 0 for ω,
        # then one inverse-iteration step for v
        for _ in range(20):
            a, b, c = v @ M @ v, v @ D @ v, v @ K @ v
            roots = np.roots([-a, 1j * b, c])
            om_new = complex(roots[np.argmin(np.abs(roots - om))])
            T = K + 1j * om_new * D - om_new**2 * M
            try:
                v = np.linalg.solve(T + 1e-14 * np.eye(m), v)
            except np.linalg.LinAlgError:
                break
            v = v / np.linalg.norm(v)
            done = abs(om_new - om) < 1e-13
            om = om_new
            if done:
                break
        return complex(om * ws / (2 * np.pi))

    # -- operating points -----------------------------------------------------------------------
    def _nulls(self, q: np.ndarray) -> tuple[np.ndarray, Any, Any]:
        """(z on the grid, displacement null, slope null) of the response with reduced coordinates ``q``."""
        L = self.model.probe.length
        z, s = self.Z @ q, self.S @ q

        def ev(which):
            def f(xl):
                Z, S = self._observe(xl)
                return (Z if which == 0 else S) @ q
            return f

        return (z, find_null(self.x_over_l, z, DISPLACEMENT_WINDOW, L, ev(0)),
                find_null(self.x_over_l, s, SLOPE_WINDOW, L, ev(1)))

    def _piezo_nulls(self) -> tuple[np.ndarray, Any, Any]:
        """z at f_CR, D-NS and S-NS of the piezo drive, searched once per contact: the piezo drive
        has no electrostatic part, so they do not depend on the cone field."""
        if self._piezo is None:
            self._piezo = self._nulls(self.reduced([self.resonance().frequency], Drive.piezo(3e-12))[0])
        return self._piezo

    def operating_points(self, cone_field: bool = True, quasistatic_hz: float = QUASISTATIC_HZ) -> OperatingPoints:
        """f_CR, rebound, D-NS, S-NS (piezo, at f_CR) and D-ESBS, S-ESBS (electrostatic, quasistatic)."""
        t0 = time.perf_counter()
        res = self.resonance()
        L = self.model.probe.length
        zr, d_ns, s_ns = self._piezo_nulls()
        _, d_esbs, s_esbs = self._nulls(self.reduced([quasistatic_hz], Drive.body_electrostatic(1.0, 1.0),
                                                     cone_field)[0])
        pts = {"d_ns": d_ns, "s_ns": s_ns, "d_esbs": d_esbs, "s_esbs": s_esbs}
        info = {"n_dofs": self.system.n_dofs, "electrostatic_dofs": self.model.field.n_dofs,
                "n_elements": self.model.m3d.n_elements, "n_probe_elements": self.model.m3d.n_probe_elements,
                "mesh": str(self.model.mesh_level), "mesh_sizes_um": self.model.m3d.sizes_um,
                "order": self.model.order, "k_star": self.springs.kz,
                "density_kg_m3": self.system.density, "density_source": self.system.density_source,
                "seconds_mesh_and_field": self.model.seconds,
                "seconds_contact": self.seconds + (time.perf_counter() - t0)}
        info = {"field_model": self.model.field.model, "cone_field": bool(cone_field),
                "eigenfrequencies_hz": [float(v) for v in self.ritz.eigenfrequencies_hz], **info}
        return OperatingPoints(
            model="fem3d", tip_model="cone-3d", resonance=res,
            contact_x_over_l=self.model.geometry.contact_position / L, rebound=rebound(zr),
            quasistatic_hz=float(quasistatic_hz), info=info, **pts)


def rebound_matched_cone(probe: Probe, rebound_value: float, k_star: float) -> dict:
    """The beam model's lateral cone stiffness that reproduces a (3-D) rebound at k* (Fig. S10a).

    ``k_cone_n_per_m``: explicit elastic cone (m4, Eq. S13 released by the 2×2 apex balance);
    ``k2_scalar_n_per_m``: the scalar compliance-limited spring (rigid tip, Eq. S18's k2). None
    (with the reason) when no stiffness in 10 N/m … 10 MN/m gives that rebound.
    """
    from ..errors import NullspotError
    from ..studies.calibration import calibrate_cone

    out: dict[str, Any] = {}
    for key, vary in (("k_cone_n_per_m", "kcone"), ("k2_scalar_n_per_m", "k2")):
        try:
            out[key] = calibrate_cone(probe, float(rebound_value), float(k_star), vary)["value_n_per_m"]
        except NullspotError as exc:
            out[key] = None
            out[f"{key}_note"] = str(exc)
    return out


def run(probe: Probe, k_star: float, *, mesh: str | float = "default", cone_field: bool = True,
        geometry: ProbeGeometry | None = None, material: Material | None = None, order: int | None = None,
        field: str = "3d") -> dict:
    """One k*: resonance + quasistatic solve → the ``nullspot fem3d`` JSON document.

    Besides the operating points (with the cone's field as asked) it reports the D-NS − D-ESBS
    separation with the cone's field on and off and the beam model's rebound-matched cone
    stiffness for this geometry (:func:`rebound_matched_cone`).
    """
    t0 = time.perf_counter()
    model = FEMModel(probe, geometry=geometry, mesh=mesh, material=material, order=order, field=field)
    contact = model.contact(k_star)
    both = {on: contact.operating_points(cone_field=on) for on in (True, False)}
    ops = both[bool(cone_field)]
    d = ops.to_dict()
    d["probe"] = probe.name
    d["k_star"] = float(k_star)
    for on, label in ((True, "on"), (False, "off")):
        sep = both[on].separation_um
        d[f"separation_cone_field_{label}_um"] = sep if math.isfinite(sep) else None
        d[f"d_esbs_cone_field_{label}_from_end_um"] = (both[on].d_esbs.from_end_um
                                                      if both[on].d_esbs.kind == "interior" else None)
    d.update(rebound_matched_cone(probe, ops.rebound, k_star))
    d["field"] = model.field.summary()
    d["seconds"] = time.perf_counter() - t0
    d["peak_memory_mb"] = peak_memory_mb()
    return d
