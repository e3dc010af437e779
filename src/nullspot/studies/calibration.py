"""Rebound and cone calibration (Figs. S10a, S17).

The on-resonance rebound |z(L)|/max|z| of the overhang is set by how strongly the contact locks the
tip's rotation. The paper fixed k_cone ≈ 2 kN/m by matching the FE rebound (≈ 0.17). Here the
rebound is computed as a function of the lateral stiffness (rigid tip) or of k_cone (explicit
cone), the k_cone (or k2) that gives a target rebound is solved for, and the rebound/separation
trade-off of Fig. S17 is traced.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ..contact import Contact
from ..errors import NullspotError, ParameterError
from ..nulls import operating_points, operating_points_batch
from ..probe import Probe
from ..solver import BeamModel
from .provenance import labelled


def _ops(probe, contact, model):
    return operating_points(probe, contact, model)


def rebound_curve(probe: Probe, k_star: float, values: np.ndarray, vary: str = "k2", model: str = "m3") -> xr.Dataset:
    """Rebound and D-NS/D-ESBS separation versus ``vary`` ∈ {"k2", "kcone"} at normal stiffness k*.

    ``k2``: rigid tip, k1 = k*, lateral spring k2 (the scalar compliance-limited spring);
    ``kcone``: isotropic k1 = k2 = k* through a cone of lateral stiffness k_cone (full 2×2, m4).
    """
    values = np.asarray(values, float)
    if values.size == 0 or np.any(~np.isfinite(values)) or np.any(values <= 0):
        raise ParameterError(f"{vary} values must be positive and finite")
    used = "m4" if vary == "kcone" else model
    if vary == "k2":  # one batch over the lateral spring
        bm = BeamModel(probe, _contact(k_star, 1.0, vary), used, lateral_stiffness=values)
        ops = operating_points_batch(bm)
    else:  # the cone stiffness is not a batch axis of the solver
        ops = [_ops(probe, _contact(k_star, v, vary), used) for v in values]
    ds = xr.Dataset(
        {"rebound": (vary, np.array([o.rebound for o in ops])),
         "separation_um": (vary, np.array([o.separation_um for o in ops]), {"units": "um"}),
         "d_ns_from_end_um": (vary, np.array([o.d_ns.from_end_um for o in ops]), {"units": "um"}),
         "d_ns_kind": (vary, np.array([o.d_ns.kind for o in ops], dtype=str)),
         "d_esbs_from_end_um": (vary, np.array([o.d_esbs.from_end_um for o in ops]), {"units": "um"}),
         "d_esbs_kind": (vary, np.array([o.d_esbs.kind for o in ops], dtype=str))},
        coords={vary: (vary, values, {"units": "N/m"})},
    )
    return labelled(ds, probe, None, used, k_star=k_star, vary=vary)


def _contact(k_star: float, v: float, vary: str) -> Contact:
    if vary == "k2":
        return Contact(normal_stiffness=k_star, lateral_stiffness=v)
    if vary == "kcone":
        return Contact.isotropic(k_star, tip_model="cone-full", cone_lateral_stiffness=v)
    raise ParameterError(f"vary must be 'k2' or 'kcone', got {vary!r}")


def calibrate_cone(probe: Probe, target_rebound: float = 0.17, k_star: float = 1e5, vary: str = "kcone",
                   bounds: tuple[float, float] = (10.0, 1e7), model: str = "m3") -> dict:
    """The k_cone (or scalar k2) whose on-resonance rebound equals ``target_rebound``."""
    if not 0 < target_rebound < 1:
        raise ParameterError(f"target rebound must lie in (0, 1), got {target_rebound:g}")

    seen: dict = {}  # the operating points of every log(value) tried: the root brentq returns is one of them

    def ops(logv):
        if logv not in seen:
            seen[logv] = _ops(probe, _contact(k_star, math.exp(logv), vary), "m4" if vary == "kcone" else model)
        return seen[logv]

    def f(logv):
        return ops(logv).rebound - target_rebound

    from scipy.optimize import brentq  # here: ~0.3 s to import, for two figures and one command

    a, b = math.log(bounds[0]), math.log(bounds[1])
    fa, fb = f(a), f(b)
    if fa * fb > 0:
        lo_r, hi_r = fa + target_rebound, fb + target_rebound
        raise NullspotError(
            f"no {vary} in [{bounds[0]:g}, {bounds[1]:g}] N/m gives rebound {target_rebound:g} at k* = {k_star:g} N/m "
            f"(rebound spans {min(lo_r, hi_r):.3f}–{max(lo_r, hi_r):.3f})"
        )
    root = brentq(f, a, b, xtol=1e-6)
    v, o = math.exp(root), ops(root)
    return {"vary": vary, "value_n_per_m": v, "target_rebound": target_rebound, "rebound": o.rebound,
            "k_star": k_star, "d_ns_from_end_um": o.d_ns.from_end_um, "d_esbs_from_end_um": o.d_esbs.from_end_um}
