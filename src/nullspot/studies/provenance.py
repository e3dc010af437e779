"""One label for every study result: where it came from (probe, contact, drive, model) and units.

Every study returns its Dataset through :func:`labelled`, which adds the flat provenance
attributes of :func:`nullspot.response.provenance_attrs` (the same ones ``solve`` writes) and a
``units`` attribute on every variable and coordinate that lacks one, from the variable's name
(:data:`UNIT_NAMES`, then the unit suffixes of :data:`UNIT_SUFFIXES`; dimensionless and
categorical values get ``"1"``). A variable whose unit cannot be told from its name is an error
of the study that made it, raised here rather than written without a unit.
"""

from __future__ import annotations

from typing import Any

import xarray as xr

from ..contact import Contact
from ..drive import Drive
from ..probe import Probe

#: Units by full variable name (SI unless the name carries a lab unit).
UNIT_NAMES: dict[str, str] = {
    "x": "m", "x_zoom": "m", "frequency": "Hz", "k1": "N/m", "k2": "N/m", "k1_fine": "N/m", "k_star": "N/m",
    "kcone": "N/m", "bias": "V", "length": "m", "width": "m", "tip_height": "m", "tip_setback": "m", "tilt": "rad",
    "spring_constant": "N/m", "mass": "kg", "free_resonance": "Hz", "tip_mass": "kg", "air_damping": "1/s",
    "x_over_l": "1", "depth": "1", "rebound": "1", "q_factor": "1", "ratio": "1", "error": "1", "model": "1",
    "combination": "1", "sample": "1", "refined": "1", "channel": "1", "unit": "1", "cone": "1", "cone_field": "1",
    "desbs_interior": "1",
}
#: Units by name ending, longest first.
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_pm_per_v_per_um", "pm/V/um"), ("_pct_per_um", "%/um"), ("_pm_per_v", "pm/V"), ("_n_per_m", "N/m"),
    ("_x_over_l", "1"), ("_from_end_um", "um"), ("_kind", "1"), ("_depth", "1"), ("_rebound", "1"),
    ("_ratio", "1"), ("_shape", "1"), ("_pct", "%"), ("_um", "um"), ("_hz", "Hz"), ("_m", "m"), ("_v", "V"),
)


def unit_for(name: str) -> str | None:
    """The unit a variable called ``name`` carries by the naming rules, or None."""
    if name in UNIT_NAMES:
        return UNIT_NAMES[name]
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return None


def with_units(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with a ``units`` attribute on every variable and coordinate (raises if one is unknown)."""
    missing = []
    for name, var in ds.variables.items():
        if "units" in var.attrs:
            continue
        unit = unit_for(str(name))
        if unit is None:
            missing.append(str(name))
        else:
            var.attrs["units"] = unit
    if missing:
        raise RuntimeError(f"no unit known for variable(s) {', '.join(missing)}: set 'units' where they are made")
    return ds


def labelled(ds: xr.Dataset, probe: Probe, contact: Contact | None = None, model: str | None = None,
             drive: Drive | None = None, **attrs: Any) -> xr.Dataset:
    """``ds`` with the study's provenance (probe, contact, drive, model), ``attrs`` and units."""
    from ..response import provenance_attrs
    from ..solver import BeamModel

    bm = BeamModel(probe, contact, model) if (model is not None and contact is not None) else None
    ds.attrs.update(provenance_attrs(probe, contact, drive, bm))
    if model is not None and bm is None:
        ds.attrs["model"] = model
    ds.attrs["probe"] = probe.name
    ds.attrs.update(attrs)
    return with_units(ds)
