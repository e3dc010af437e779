"""nullspot.fem3d: an open 3-D electromechanical probe model (the paper's COMSOL model, with NGSolve).

Geometry (lever + pyramidal/conical tip, tilted above a grounded plane, or an STL) → Netgen mesh
(probe + air) → Laplace in the air, Maxwell-stress traction split into lever body / overhang / tip
cone → frequency-domain linear elasticity with apex contact springs/dashpots and the beam's
mass-proportional damping, contact modes and a Ritz reduced model → the beam model's observables
(z, dz_dx on (frequency, x); f_CR; D-NS, S-NS, D-ESBS, S-ESBS; rebound).

Needs the ``fem3d`` extra (NGSolve with Netgen/OpenCascade). This package imports without it;
everything that meshes or solves raises :class:`FEMNotInstalledError` with the install hint.

    >>> import nullspot as ns
    >>> from nullspot.fem3d import FEMModel
    >>> model = FEMModel(ns.preset("multi75e-g"), mesh="default")
    >>> ops = model.contact(1e5).operating_points()            # doctest: +SKIP
    >>> ds = model.contact(1e5).solve([30e3, ops.resonance.frequency])  # doctest: +SKIP
"""

from __future__ import annotations

from .._lazy import lazy_exports
from .errors import INSTALL_HINT, FEMError, FEMGeometryError, FEMNotInstalledError, FEMSolveError, require_ngsolve

_LAZY = {
    "ProbeGeometry": "geometry", "build_mesh": "geometry", "lever_thickness": "geometry", "MESH_LEVELS": "geometry",
    "Material": "mechanics", "ContactSprings": "mechanics",
    "solve_field": "electrostatics",
    "OperatingPoints": "observables", "find_null": "observables",
    "FEMModel": "model", "ContactSolution": "model", "run": "model", "rebound_matched_cone": "model",
    "beam_agreement": "compare", "calibrate_cone_to_fem": "compare", "separation_vs_kstar": "compare",
    "f_cr_limits": "compare", "AGREEMENT_TOLERANCE": "compare",
    "parameter_sweep": "sensitivity", "sensitivities": "sensitivity", "CHOICES": "sensitivity",
    "figure_fem3d": "figures",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


def available() -> bool:
    """True when NGSolve/Netgen can be imported."""
    try:
        require_ngsolve()
    except FEMNotInstalledError:
        return False
    return True


__all__ = ["INSTALL_HINT", "FEMError", "FEMGeometryError", "FEMNotInstalledError", "FEMSolveError", "available",
           "require_ngsolve", *sorted(_LAZY)]
