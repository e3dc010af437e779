"""Probe-geometry design study (Fig. S11): D-NS, D-ESBS and their separation over probe parameters.

Any numeric probe field can be an axis (SI names, e.g. ``tip_height``, ``tilt``, ``tip_setback``);
several axes form a full grid. Each grid point is one operating-point evaluation at a fixed
contact; grid points are independent tasks for the executor.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import xarray as xr

from ..contact import Contact
from ..errors import NullspotError, ParameterError
from ..nulls import operating_points
from ..parallel import run_tasks
from ..probe import LAB_FIELDS, Probe

#: Probe fields that can be swept (SI attribute names).
DESIGN_AXES = ("length", "width", "tip_height", "tilt", "tip_setback", "spring_constant", "mass",
               "free_resonance", "tip_mass", "air_damping")


def _point(args) -> dict:
    probe, changes, contact, model = args
    try:
        p = probe.replace(**changes)
        o = operating_points(p, contact, model)
    except NullspotError as exc:  # e.g. setback ≥ length for this combination
        return {"error": str(exc)}
    return {"f_cr_hz": o.resonance.frequency, "d_ns": o.d_ns.from_end_um, "d_ns_kind": o.d_ns.kind,
            "d_esbs": o.d_esbs.from_end_um, "d_esbs_kind": o.d_esbs.kind,
            "contact_from_end_um": p.tip_setback * 1e6, "error": ""}


def design_study(
    base: Probe,
    axes: dict[str, np.ndarray],
    contact: Contact | None = None,
    model: str = "m4",
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
) -> xr.Dataset:
    """Operating points over a grid of probe parameters (dims = axis names, SI values)."""
    if not axes:
        raise ParameterError("give at least one design axis")
    for name, values in axes.items():
        if name not in DESIGN_AXES:
            raise ParameterError(f"{name!r} is not a probe parameter; design axes: {', '.join(DESIGN_AXES)}")
        if np.size(values) == 0:
            raise ParameterError(f"design axis {name} is empty")
    contact = contact or Contact.isotropic(1e4, tip_model="cone-full")
    names = list(axes)
    grids = [np.asarray(axes[n], float).ravel() for n in names]
    combos = list(itertools.product(*grids))
    base_fields = {f.name for f in dataclasses.fields(base)}
    tasks = []
    for combo in combos:
        changes = dict(zip(names, combo))
        if "mass" in changes and base.free_resonance is not None:
            changes["free_resonance"] = None
        if "free_resonance" in changes and base.mass is not None:
            changes["mass"] = None
        assert set(changes) <= base_fields
        tasks.append((base, changes, contact, model))
    res = run_tasks(_point, tasks, scheduler=scheduler, workers=workers, progress=progress, desc="design",
                    serial_below=64)
    shape = tuple(g.size for g in grids)

    def arr(key, dtype=float, fill=math.nan):
        return np.array([r.get(key, fill) if not r["error"] else fill for r in res], dtype=dtype).reshape(shape)

    d_ns, d_es = arr("d_ns"), arr("d_esbs")
    es_kind = arr("d_esbs_kind", object, "none").astype(str)
    ds = xr.Dataset(
        {"f_cr_hz": (names, arr("f_cr_hz"), {"units": "Hz"}),
         "d_ns_from_end_um": (names, d_ns, {"units": "um"}),
         "d_ns_kind": (names, arr("d_ns_kind", object, "none").astype(str)),
         "d_esbs_from_end_um": (names, d_es, {"units": "um"}),
         "d_esbs_kind": (names, es_kind),
         "separation_um": (names, np.where(es_kind == "interior", d_ns - d_es, np.nan),
                           {"units": "um", "long_name": "D-NS − D-ESBS (from the end); NaN: no interior D-ESBS"}),
         "contact_from_end_um": (names, arr("contact_from_end_um"), {"units": "um"}),
         "error": (names, np.array([r["error"] for r in res], dtype=str).reshape(shape))},
        coords={n: (n, g, {"units": _unit(n)}) for n, g in zip(names, grids)},
    )
    ds.attrs.update({"model": model, "k1": contact.normal_stiffness, "k2": contact.k2,
                     "tip_model": contact.tip_model, "base_probe": base.name})
    return ds


def _unit(name: str) -> str:
    return {"tilt": "rad", "spring_constant": "N/m", "mass": "kg", "free_resonance": "Hz", "tip_mass": "kg",
            "air_damping": "1/s"}.get(name, "m")


def parse_axis(text: str) -> tuple[str, np.ndarray]:
    """``tip_height_um=5:50:20`` (lab-unit field, START:STOP:N) -> ("tip_height", SI values)."""
    try:
        key, rng = text.split("=", 1)
        a, b, n = rng.split(":")
        start, stop, num = float(a), float(b), int(n)
    except ValueError:
        raise ParameterError(f"design axis must look like tip_height_um=5:50:20, got {text!r}") from None
    key = key.strip()
    if key not in LAB_FIELDS or key == "name":
        valid = ", ".join(k for k in LAB_FIELDS if k != "name")
        raise ParameterError(f"{key!r} is not a probe parameter; use one of {valid}")
    if num < 1 or not (math.isfinite(start) and math.isfinite(stop)):
        raise ParameterError(f"design axis {key} needs finite bounds and N ≥ 1, got {rng!r}")
    attr, scale = LAB_FIELDS[key]
    return attr, np.linspace(start, stop, num) * scale
