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
from ..nulls import operating_points, separation_um
from ..parallel import run_tasks
from ..probe import LAB_FIELDS, Probe
from .provenance import labelled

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
    ns_kind = arr("d_ns_kind", object, "none").astype(str)
    ds = xr.Dataset(
        {"f_cr_hz": (names, arr("f_cr_hz"), {"units": "Hz"}),
         "d_ns_from_end_um": (names, d_ns, {"units": "um"}),
         "d_ns_kind": (names, ns_kind),
         "d_esbs_from_end_um": (names, d_es, {"units": "um"}),
         "d_esbs_kind": (names, es_kind),
         "separation_um": (names, separation_um(d_ns, ns_kind, d_es, es_kind),
                           {"units": "um", "long_name": "D-NS − D-ESBS (from the end); NaN unless both interior"}),
         "contact_from_end_um": (names, arr("contact_from_end_um"), {"units": "um"}),
         "error": (names, np.array([r["error"] for r in res], dtype=str).reshape(shape))},
        coords={n: (n, g) for n, g in zip(names, grids)},
    )
    return labelled(ds, base, contact, model, k1=contact.normal_stiffness, k2=contact.k2, base_probe=base.name)


def parse_axis(text: str, option: str = "design axis") -> tuple[str, np.ndarray]:
    """``tip_height_um=5:50:20`` (lab-unit field, START:STOP:N) -> ("tip_height", SI values).

    The text is parsed by the one range parser of :mod:`nullspot.cli_kit`; errors name ``option``.
    """
    from ..cli_kit import parse_range, split_assignment

    key, rng = split_assignment(text, option, metavar="FIELD=START:STOP:N", example="tip_height_um=5:50:20")
    if key not in LAB_FIELDS or key == "name":
        valid = ", ".join(k for k in LAB_FIELDS if k != "name")
        raise ParameterError(f"{key!r} is not a probe parameter; use one of {valid}")
    attr, scale = LAB_FIELDS[key]
    return attr, parse_range(rng, f"{option} {key}", "lin", min_points=1, example="5:50:20") * scale
