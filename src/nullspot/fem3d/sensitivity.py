"""Which geometric or material choice moves the 3-D observables, and by how much (issue #12).

:func:`parameter_sweep` varies one choice of the 3-D probe at a time about the built-in
Multi75E-G geometry — tip height H, apex patch half-width, tip half-angle α, a rotated tip (axis
tilt β), a hollow tip (wall thickness), the tip's Young's modulus, a Pt coating of the tip (its
mass), the lever length L (225 µm measured vs the paper's 240 µm FE geometry), Poisson's ratio —
and returns f_CR, the rebound |z(L)|/max|z|, D-NS, D-ESBS and their separation (the cone's field on
and off) versus (value, k*) as an ``xarray.Dataset``. :func:`sensitivities` turns a sweep into
d quantity / d parameter (central difference about the base value) with the range swept.

Nothing here is fitted: every value is a physical choice of the probe, and the base geometry is the
one of :meth:`~nullspot.fem3d.geometry.ProbeGeometry.from_probe`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import ParameterError
from ..probe import Probe, preset
from .geometry import SI_DENSITY, SI_YOUNG, ProbeGeometry
from .mechanics import Material

#: Density of Pt, kg/m³ (the coating of the paper's Multi75E-G probe).
PT_DENSITY = 21450.0

#: The observables a sweep records (per k*; ``*_on``/``*_off``: the cone's field on/off).
QUANTITIES = ("f_cr_hz", "rebound", "d_ns_from_end_um", "d_esbs_from_end_um_on", "d_esbs_from_end_um_off",
              "separation_um_on", "separation_um_off")
UNITS = {"f_cr_hz": "Hz", "rebound": "1", "d_ns_from_end_um": "um", "d_esbs_from_end_um_on": "um",
         "d_esbs_from_end_um_off": "um", "separation_um_on": "um", "separation_um_off": "um"}


@dataclass(frozen=True)
class Choice:
    """One geometric or material choice: its unit, base value and how it enters the model."""

    name: str
    unit: str
    base: float
    apply: Callable[[Probe, float], tuple[Probe, dict, dict]]  # -> (probe, geometry kwargs, model kwargs)
    description: str


def _geo(**kw):
    return lambda probe, v: (probe, {k: f(v) for k, f in kw.items()}, {})


def _pt_coated_tip(probe: Probe, nm: float):
    g = ProbeGeometry.from_probe(probe)
    a = math.tan(g.tip_half_angle)
    H = g.tip_height
    lateral_area = 4 * (a * H) * math.sqrt(H * H + (a * H) ** 2)  # four triangular flanks of the pyramid
    rho = SI_DENSITY + PT_DENSITY * nm * 1e-9 * lateral_area / g.tip_volume()
    return probe, {}, {"tip_material": Material(young=SI_YOUNG, density=rho)}


CHOICES: dict[str, Choice] = {c.name: c for c in (
    Choice("tip_height_um", "um", 12.0, lambda p, v: (p.replace(tip_height=v * 1e-6), {}, {}),
           "tip height H (apex below the lever underside)"),
    Choice("apex_radius_um", "um", 0.3, _geo(apex_radius=lambda v: v * 1e-6),
           "half-width of the flat apex patch carrying the contact springs"),
    Choice("tip_half_angle_deg", "deg", 20.0, _geo(tip_half_angle=math.radians),
           "half-angle α of the pyramid's flanks"),
    Choice("tip_axis_tilt_deg", "deg", 0.0, _geo(tip_axis_tilt=math.radians),
           "rotated tip: apex H tan β towards the free end of the base centre"),
    Choice("tip_wall_um", "um", math.inf, _geo(tip_wall=lambda v: None if not math.isfinite(v) else v * 1e-6),
           "hollow tip: wall thickness (inf = solid)"),
    Choice("tip_young_gpa", "GPa", 170.0, lambda p, v: (p, {}, {"tip_material": Material(young=v * 1e9)}),
           "Young's modulus of the tip (the lever keeps 170 GPa)"),
    Choice("pt_coating_nm", "nm", 0.0, _pt_coated_tip,
           "Pt coating of the tip's flanks: tip density ρ_Si + ρ_Pt δ A/V (stiffness unchanged)"),
    Choice("length_um", "um", 225.0, lambda p, v: (p.replace(length=v * 1e-6), {}, {}),
           "lever length L at the same k, f_free and Δx (paper's FE geometry: 240 µm)"),
    Choice("poisson", "1", 0.28, lambda p, v: (p, {}, {"material": Material(poisson=v)}),
           "Poisson's ratio of the probe"),
)}


def _point(o, key: str) -> float:
    p = getattr(o, key)
    return p.from_end_um if p.kind == "interior" else math.nan


def evaluate(probe: Probe, k_stars, mesh: str | float = "default", geometry_kwargs: dict | None = None,
             model_kwargs: dict | None = None) -> dict:
    """The :data:`QUANTITIES` at each k* for one probe/geometry/material (lists, JSON-ready)."""
    from .model import FEMModel

    geo = ProbeGeometry.from_probe(probe, **(geometry_kwargs or {}))
    fem = FEMModel(probe, geometry=geo, mesh=mesh, **(model_kwargs or {}))
    out: dict[str, list] = {q: [] for q in QUANTITIES}
    for k in k_stars:
        c = fem.contact(float(k))
        on, off = c.operating_points(cone_field=True), c.operating_points(cone_field=False)
        vals = {"f_cr_hz": on.resonance.frequency, "rebound": on.rebound, "d_ns_from_end_um": _point(on, "d_ns"),
                "d_esbs_from_end_um_on": _point(on, "d_esbs"), "d_esbs_from_end_um_off": _point(off, "d_esbs"),
                "separation_um_on": on.separation_um, "separation_um_off": off.separation_um}
        for q in QUANTITIES:
            out[q].append(float(vals[q]))
    out["n_elements"] = fem.m3d.n_elements
    return out


def _value_dataset(doc: dict, ks: np.ndarray):
    """One value's :func:`evaluate` result as a Dataset on ``k_star`` (what the cache stores)."""
    import xarray as xr

    return xr.Dataset({q: ("k_star", np.asarray(doc[q], float), {"units": UNITS[q]}) for q in QUANTITIES},
                      coords={"k_star": ("k_star", ks, {"units": "N/m"})}, attrs={"n_elements": int(doc["n_elements"])})


def parameter_sweep(name: str, values, k_stars=(1e3, 1e4, 1e5, 1e6, 1e7), *, probe: Probe | None = None,
                    mesh: str | float = "default", cache_dir: str | Path | None = None):
    """The 3-D observables versus one choice (``name`` in :data:`CHOICES`) and k*.

    With ``cache_dir`` each value's result is cached there (:func:`nullspot.fem3d.cache.cached`),
    keyed by the probe (every field), the choice and its value, the mesh, the k* and the 3-D
    model's source.
    """
    import xarray as xr

    from .cache import cached

    if name not in CHOICES:
        raise ParameterError(f"choice must be one of {', '.join(CHOICES)}, got {name!r}")
    choice = CHOICES[name]
    probe = preset("multi75e-g") if probe is None else probe
    vals = np.asarray(values, float)
    ks = np.asarray(k_stars, float)
    data = {q: np.full((vals.size, ks.size), np.nan) for q in QUANTITIES}
    for i, v in enumerate(vals):
        def compute(v=float(v)):
            pr, gk, mk = choice.apply(probe, v)
            return _value_dataset(evaluate(pr, ks, mesh, gk, mk), ks)

        if cache_dir is None:
            one = compute()
        else:
            key = {"what": f"sensitivity-{name}", "probe": probe.to_lab_units(), "choice": name, "value": float(v),
                   "mesh": mesh, "k_stars": ks.tolist()}
            one = cached(key, compute, folder=cache_dir)
        for q in QUANTITIES:
            data[q][i] = one[q].values
    dims = (name, "k_star")
    return xr.Dataset(
        {q: (dims, data[q], {"units": UNITS[q]}) for q in QUANTITIES},
        coords={name: (name, vals, {"units": choice.unit, "long_name": choice.description}),
                "k_star": ("k_star", ks, {"units": "N/m"})},
        attrs={"probe": probe.name, "mesh": str(mesh), "choice": name, "base_value": choice.base},
    )


def sensitivities(ds, at: float | None = None) -> dict:
    """d quantity / d parameter at the base value per k*, and each quantity's range over the sweep:
    ``{quantity: {"slope": [...], "min": [...], "max": [...]}}`` (slopes per unit of the parameter).

    The slope is the central difference of the base value's two neighbours, or the one-sided
    difference with the nearer neighbour when the other is more than 3× farther (e.g. a rigid-tip
    point far out in a sweep of E) or missing. An infinite base (a solid tip's wall) has no slope.
    """
    name = ds.attrs["choice"]
    x = np.asarray(ds[name].values, float)
    base = float(ds.attrs["base_value"] if at is None else at)
    out = {}
    fin = np.isfinite(x)
    j = int(np.argmin(np.where(fin, np.abs(x - base), np.inf))) if math.isfinite(base) else -1
    below = [i for i in range(x.size) if fin[i] and x[i] < base]
    above = [i for i in range(x.size) if fin[i] and x[i] > base]
    lo = max(below, key=lambda i: x[i]) if below else None
    hi = min(above, key=lambda i: x[i]) if above else None
    for q in QUANTITIES:
        y = ds[q].values
        if j < 0 or not np.isclose(x[j], base) or (lo is None and hi is None):
            slope = np.full(y.shape[1], np.nan)
        elif lo is not None and hi is not None and max(x[hi] - base, base - x[lo]) <= 3 * min(x[hi] - base, base - x[lo]):
            slope = (y[hi] - y[lo]) / (x[hi] - x[lo])
        else:
            k = lo if hi is None or (lo is not None and base - x[lo] < x[hi] - base) else hi
            slope = (y[k] - y[j]) / (x[k] - x[j])
        out[q] = {"slope": [float(v) for v in slope],
                  "min": [float(np.nanmin(c)) if np.isfinite(c).any() else math.nan for c in y.T],
                  "max": [float(np.nanmax(c)) if np.isfinite(c).any() else math.nan for c in y.T]}
    return out
