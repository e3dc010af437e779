"""Electrostatics: Laplace's equation in the air box, the probe at 1 V, the sample grounded.

The potential φ (H1, order p) solves Δφ = 0 in ``air`` with φ = 1 on the probe surface (``lever``,
``cone``, ``apex``), φ = 0 on ``sample`` and zero normal field (natural condition) on the outer
faces of the box, on the chip plane x = 0 and on the mirror plane. For V = ΔV + V_AC cos ωt the
first harmonic of the Maxwell stress is T = ε₀ V_AC ΔV (2 E₁⊗E₁ − |E₁|² I) with E₁ = −∇φ the field
per volt, and the traction on the probe is T n (n out of the probe) — ε₀ V_AC ΔV |E₁|² n on a
conductor.

The load on the mechanical DOFs is computed in the variationally consistent (virtual-work) form
∮_Γ (T n)·ψ ds = −∫_air T : ∇ψ dx (div T = 0 in the air), which converges like the field energy,
whereas squaring a surface trace of ∇φ converges poorly at the lever's edges (checked in the tests
against the energy derivative dC/ds of the capacitance). The traction is split into the lever
body, the overhang and the tip cone with a continuous partition of unity χ in the air: the cone
share is χ_c = clamp(−z/δ, 0, 1) (1 on the flanks and apex below z = −δ, 0 on the lever), the
overhang share (1 − χ_c)·ramp((x − x_c)/δ) — so the split is smeared over δ = the lever thickness
at the cone/lever junction and at x = x_c (the sum of the parts is exact).

``field="parallel-plate"`` replaces the 3-D field by the beam model's load (Eq. S4): a traction
−cos φ ε₀/d(x)² along the lever normal on the lever underside only, with d(x) the beam's gap
measured from the lever mid-plane (the beam's axis: H + t/2 above the apex).
It is the check that the 3-D mechanics reproduces the beam's D-ESBS when both see the same load.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..drive import VACUUM_PERMITTIVITY
from ..errors import ParameterError
from .errors import require_ngsolve
from .geometry import Mesh3D

#: ε₀ in µN/V² (µm units: ε₀·(V/µm)² is a stress in MPa = µN/µm²).
EPS0_UM = VACUUM_PERMITTIVITY * 1e6

PARTS: tuple[str, ...] = ("body", "overhang", "cone")
FIELD_MODELS: tuple[str, ...] = ("3d", "parallel-plate")


@dataclass
class FieldSolution:
    """The potential, the projected field and the traction split by region (per V_AC·ΔV = 1 V²)."""

    m3d: Mesh3D
    model: str
    phi: Any = None
    E: Any = None
    n_dofs: int = 0
    seconds: float = 0.0
    forces_n: dict = field(default_factory=dict)  # part -> whole-probe force (N) in the lever frame
    traction: dict = field(default_factory=dict)  # parallel-plate: part -> (boundary, traction CF)
    capacitance_f: float = math.nan

    def summary(self) -> dict:
        return {"field_model": self.model, "n_dofs": self.n_dofs, "seconds": self.seconds,
                "capacitance_f": self.capacitance_f if math.isfinite(self.capacitance_f) else None,
                "force_n_per_v2": {k: [float(c) for c in v] for k, v in self.forces_n.items()},
                "normal_force_share": self.normal_shares()}

    def normal_shares(self) -> dict:
        """Share of each part in the total force along the lever normal (−z: towards the sample)."""
        fz = {k: -v[2] for k, v in self.forces_n.items()}
        tot = sum(fz.values())
        return {k: (v / tot if tot else math.nan) for k, v in fz.items()}


def _masks(m3d: Mesh3D):
    from ngsolve import IfPos, x

    xc = m3d.geometry.contact_position * 1e6
    over = IfPos(x - xc, 1.0, 0.0)
    return {"body": ("lever", 1.0 - over), "overhang": ("lever", over), "cone": ("cone|apex", 1.0)}


def solve_field(m3d: Mesh3D, order: int = 2, model: str = "3d") -> FieldSolution:
    """Solve the electrostatic problem (or set up the parallel-plate load) on ``m3d``."""
    ngs = require_ngsolve()
    from ngsolve import (BND, H1, BilinearForm, CoefficientFunction, GridFunction, IfPos, Integrate,
                         InnerProduct, Norm, VectorH1, dx, grad, specialcf, x)

    if model not in FIELD_MODELS:
        raise ParameterError(f"field model must be one of {', '.join(FIELD_MODELS)}, got {model!r}")
    t0 = time.perf_counter()
    mesh = m3d.mesh
    g = m3d.geometry
    sol = FieldSolution(m3d=m3d, model=model)
    n = specialcf.normal(3)
    masks = _masks(m3d)
    if model == "3d":
        V = H1(mesh, order=int(order), definedon=mesh.Materials("air"), dirichlet="lever|cone|apex|sample")
        phi = GridFunction(V)
        phi.Set(1.0, BND, definedon=mesh.Boundaries("lever|cone|apex"))
        u, v = V.TnT()
        with ngs.TaskManager():
            a = BilinearForm(grad(u) * grad(v) * dx("air"), symmetric=True).Assemble()
            r = (-a.mat * phi.vec).Evaluate()
            phi.vec.data += a.mat.Inverse(V.FreeDofs(), inverse="sparsecholesky") * r
        sol.phi, sol.n_dofs = phi, int(sum(V.FreeDofs()))
        # capacitance of the (whole) probe, F: C = ε₀ ∫|∇φ|² (per V², 1 V on the probe)
        sol.capacitance_f = float(Integrate(grad(phi) * grad(phi), mesh, definedon=mesh.Materials("air"))
                                  * m3d.mirror_factor * VACUUM_PERMITTIVITY * 1e-6)
    else:
        s, c = math.sin(g.tilt), math.cos(g.tilt)
        H, xc = (g.tip_height + g.thickness / 2) * 1e6, g.contact_position * 1e6  # mid-plane gap (beam axis)
        d = H * c + (xc - x) * s
        under = IfPos(-n[2] - 0.5, 1.0, 0.0)  # lever faces whose outward normal is −z
        pp = CoefficientFunction((0.0, 0.0, -c * EPS0_UM / (d * d)))
        for part, (bnd, mask) in masks.items():
            if part != "cone":
                sol.traction[part] = (bnd, mask * under * pp)
    sol.seconds = time.perf_counter() - t0
    return sol


def _partition(m3d: Mesh3D):
    """(χ, ∇χ) of each part: a continuous partition of unity in the air (see the module notes)."""
    from ngsolve import CoefficientFunction, IfPos, x, z

    g = m3d.geometry
    delta = g.thickness * 1e6
    xc = g.contact_position * 1e6
    zz = -z / delta
    chi_c = IfPos(zz - 1.0, 1.0, IfPos(zz, zz, 0.0))
    dchi_c = CoefficientFunction((0.0, 0.0, IfPos(zz - 1.0, 0.0, IfPos(zz, -1.0 / delta, 0.0))))
    ss = (x - xc) / delta + 0.5
    ramp = IfPos(ss - 1.0, 1.0, IfPos(ss, ss, 0.0))
    dramp = CoefficientFunction((IfPos(ss - 1.0, 0.0, IfPos(ss, 1.0 / delta, 0.0)), 0.0, 0.0))
    chi_o = (1 - chi_c) * ramp
    dchi_o = -ramp * dchi_c + (1 - chi_c) * dramp
    chi_b = (1 - chi_c) * (1 - ramp)
    dchi_b = -(1 - ramp) * dchi_c - (1 - chi_c) * dramp
    return {"body": (chi_b, dchi_b), "overhang": (chi_o, dchi_o), "cone": (chi_c, dchi_c)}


def traction_loads(sol: FieldSolution, system) -> dict:
    """Mechanical load vectors (free DOFs, µN per V_AC·ΔV = 1 V²) of each part; also fills
    ``sol.forces_n`` (whole-probe force of each part, N, lever frame)."""
    ngs = require_ngsolve()
    from ngsolve import GridFunction, Id, InnerProduct, LinearForm, OuterProduct, ds, dx, grad

    out = {}
    fes = system.fes
    v = fes.TestFunction()
    mesh = sol.m3d.mesh
    with ngs.TaskManager():
        if sol.model == "3d":
            E = -grad(sol.phi)
            T = EPS0_UM * (2 * OuterProduct(E, E) - InnerProduct(E, E) * Id(3))
            for part, (chi, dchi) in _partition(sol.m3d).items():
                lf = LinearForm(fes)
                lf += -InnerProduct(T, chi * grad(v) + OuterProduct(v, dchi)) * dx("air", bonus_intorder=2)
                lf.Assemble()
                out[f"es_{part}"] = system._np(lf.vec)
        else:
            for part in PARTS:
                if part not in sol.traction:
                    out[f"es_{part}"] = np.zeros(system.free.size)
                    continue
                bnd, cf = sol.traction[part]
                lf = LinearForm(fes)
                lf += cf * v * ds(definedon=mesh.Boundaries(bnd))
                lf.Assemble()
                out[f"es_{part}"] = system._np(lf.vec)
        # total force of each part: pair the load with the interpolant of a rigid translation
        unit = []
        for k in range(3):
            gf = GridFunction(fes)
            gf.Set(ngs.CoefficientFunction(tuple(1.0 if i == k else 0.0 for i in range(3))))
            unit.append(system._np(gf.vec))
    for part in PARTS:
        f = np.array([out[f"es_{part}"] @ unit[k] for k in range(3)]) * sol.m3d.mirror_factor
        if sol.m3d.geometry.symmetric:
            f[1] = 0.0
        sol.forces_n[part] = f * 1e-6  # µN -> N
    return out
