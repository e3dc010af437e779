"""Top and side view combined into a probe geometry and a :class:`nullspot.Probe`.

What the SEM cannot see — spring constant, free resonance (hence mass), tip mass, air damping and,
for a loose probe, the mounting tilt — comes from a base probe (a preset or a probe file) and is
named as such in :attr:`ProbeGeometry.sources`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

from ..probe import Probe, preset
from .errors import SEMWarning
from .measurement import Measurement
from .sanity import check_geometry
from .side_view import SideView
from .top_view import TopView


@dataclass(frozen=True)
class ProbeGeometry:
    """Measured geometry (µm, degrees, with errors) plus the base probe for the rest."""

    length: Measurement
    width: Measurement
    tip_setback: Measurement
    tip_height: Measurement
    tilt_deg: float
    base_probe: Probe
    top: TopView
    side: SideView | None = None
    sources: dict[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def thickness(self) -> Measurement | None:
        """Lever thickness from the side view, or None without one."""
        return None if self.side is None else self.side.thickness

    @property
    def tip_half_angle(self) -> Measurement | None:
        """Tip cone half-angle from the side view, or None without one."""
        return None if self.side is None else self.side.tip_half_angle

    def to_probe(self, name: str | None = None) -> Probe:
        """The base probe with the SEM-measured length, width, tip height, setback and tilt."""
        return self.base_probe.replace(
            length=self.length.value * 1e-6, width=self.width.value * 1e-6,
            tip_height=self.tip_height.value * 1e-6, tip_setback=self.tip_setback.value * 1e-6,
            tilt=math.radians(self.tilt_deg), name=name or f"sem({self.base_probe.name})",
        )

    def as_dict(self) -> dict[str, Any]:
        """Every measured quantity with its uncertainty, as flat ``NAME_um`` / ``NAME_err_um`` keys."""
        out: dict[str, Any] = {}
        for key in ("length", "width", "tip_setback", "tip_height"):
            out.update(getattr(self, key).as_dict(key))
        if self.thickness is not None:
            out.update(self.thickness.as_dict("thickness"))
        if self.tip_half_angle is not None:
            out.update(self.tip_half_angle.as_dict("tip_half_angle"))
        out["tilt_deg"] = self.tilt_deg
        out["end_shape"] = self.top.end_shape
        out["sources"] = dict(self.sources)
        out["notes"] = list(self.notes)
        out["top_view"] = self.top.as_dict()
        if self.side is not None:
            out["side_view"] = self.side.as_dict()
        return out


def _weighted(a: Measurement, b: Measurement) -> Measurement:
    wa, wb = 1.0 / max(a.error, 1e-12) ** 2, 1.0 / max(b.error, 1e-12) ** 2
    return Measurement((a.value * wa + b.value * wb) / (wa + wb), (wa + wb) ** -0.5)


def _from_base(base: Probe, field_name: str, label: str, why: str, sources: dict, notes: list) -> Measurement:
    """The base probe's value of a dimension the views did not measure (error NaN), with a warning."""
    m = Measurement(getattr(base, field_name) * 1e6, float("nan"))
    sources[field_name] = f"base probe {base.name} ({why.split(', ')[0]})"
    msg = f"{label} not measured ({why}): using {m.value:g} µm from {base.name}"
    notes.append(msg)
    warnings.warn(msg, SEMWarning, stacklevel=3)
    return m


def combine(
    top: TopView,
    side: SideView | None = None,
    *,
    base_probe: Probe | None = None,
    tilt_deg: float | None = None,
) -> ProbeGeometry:
    """Merge the views: L, w from the top; H from the side; Δx from both (weighted) or either."""
    base = base_probe or preset("multi75e-g")
    sources = {
        "length": "top view", "width": "top view",
        "spring_constant": f"base probe {base.name} (not measurable by SEM)",
        "free_resonance/mass": f"base probe {base.name} (not measurable by SEM)",
    }
    notes: list[str] = []
    # tip setback; the top view sees the centre of the tip's footprint, the apex of a rotated tip
    # lies the side view's apex–base offset nearer the free end
    if top.tip_setback is not None and side is not None:
        a, b = top.tip_setback, side.tip_setback
        if top.apex_from == "footprint":
            off = side.tip_base_offset
            a = Measurement(a.value - off.value, math.hypot(a.error, off.error))
            if abs(off.value) > 2.0 * off.error:
                notes.append(f"the tip is rotated: its apex lies {off.value:.2f} ± {off.error:.2f} µm from its base centre "
                             "along the lever (side view); the top view's footprint centre was moved by that")
        if abs(a.value - b.value) > 3.0 * math.hypot(a.error, b.error):
            msg = (f"tip setback from the top view ({a.value:.2f} ± {a.error:.2f} µm) and the side view "
                   f"({b.value:.2f} ± {b.error:.2f} µm) disagree; using their weighted mean")
            notes.append(msg)
            warnings.warn(msg, SEMWarning, stacklevel=2)
        setback = _weighted(a, b)
        sources["tip_setback"] = "top and side views (weighted mean)"
    elif top.tip_setback is not None:
        setback, sources["tip_setback"] = top.tip_setback, "top view"
    elif side is not None:
        setback, sources["tip_setback"] = side.tip_setback, "side view"
    else:
        setback = _from_base(base, "tip_setback", "tip setback", "no tip in the top view, no side view", sources, notes)
    if side is not None:
        height, sources["tip_height"] = side.tip_height, "side view"
    else:
        height = _from_base(base, "tip_height", "tip height", "no side view", sources, notes)
    if tilt_deg is None:
        tilt = math.degrees(base.tilt)
        sources["tilt"] = f"base probe {base.name} (mounting tilt is not visible in the SEM)"
    else:
        tilt = float(tilt_deg)
        sources["tilt"] = "given"
    geom = ProbeGeometry(top.length, top.width, setback, height, tilt, base, top, side, sources,
                         tuple(notes) + top.notes + (side.notes if side else ()))
    check_geometry(geom)
    return geom
