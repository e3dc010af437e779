"""The cantilever probe: geometry, stiffness, mass and damping (Table S1).

A :class:`Probe` is immutable and validated on construction. SI units throughout (metres, N/m,
kg, radians, s⁻¹); :meth:`Probe.from_lab_units` and :func:`load_probe` accept the lab's units with
the unit in the field name (``length_um``, ``tilt_deg``, ...).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError, check_range

#: First root of 1 + cos(x)·cosh(x) = 0, the clamped–free eigenvalue β₁L. The paper rounds it to
#: 1.875 (Table S1 footnote) and the issue to 1.87510407; we use the full double-precision root.
BETA1_L = 1.8751040687119611


@dataclass(frozen=True)
class Probe:
    """A clamped, tilted cantilever with a tip set back from its free end.

    Parameters (paper symbols in brackets):

    - ``length`` [L] total lever length, m.
    - ``width`` [w] lever width, m (enters the electrostatic load, Eq. S4).
    - ``tip_height`` [H] tip height, m.
    - ``tilt`` [φ] mounting tilt of the lever relative to the sample, rad, in (−π/2, π/2).
    - ``tip_setback`` [Δx] distance of the tip from the free end, m; contact at x_c = L − Δx.
    - ``spring_constant`` [k] static spring constant, N/m; flexural rigidity EI = k L³/3.
    - ``mass`` [m] total lever mass, kg, *or* ``free_resonance`` [f_free] first free flexural
      resonance, Hz, from which m = (β₁L)⁴·EI/(L³·ω_free²) (Table S1 footnote). Give exactly one.
    - ``tip_mass`` [m_T] lumped tip mass, kg (Eqs. S6, S8).
    - ``air_damping`` [g] viscous damping coefficient of Eq. S1, s⁻¹.

    Valid ranges are wide physical bounds (e.g. 0.1 µm ≤ L ≤ 10 cm, 1 µN/m ≤ k ≤ 1 MN/m) that keep
    every derived quantity inside floating-point range.
    """

    length: float
    width: float
    tip_height: float
    tilt: float
    tip_setback: float
    spring_constant: float
    mass: float | None = None
    free_resonance: float | None = None
    tip_mass: float = 0.0
    air_damping: float = 100.0
    name: str = "custom"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "length", check_range("length", self.length, 1e-7, 0.1, unit="m"))
        set_(self, "width", check_range("width", self.width, 0.0, 0.1, low_inclusive=False, unit="m"))
        set_(self, "tip_height", check_range("tip_height", self.tip_height, 0.0, 1e-3, unit="m"))
        set_(
            self,
            "tilt",
            check_range("tilt", self.tilt, -math.pi / 2, math.pi / 2, low_inclusive=False,
                        high_inclusive=False, unit="rad"),
        )
        set_(
            self,
            "tip_setback",
            check_range("tip_setback", self.tip_setback, 0.0, self.length, high_inclusive=False, unit="m"),
        )
        set_(
            self,
            "spring_constant",
            check_range("spring_constant", self.spring_constant, 1e-6, 1e6, unit="N/m"),
        )
        if (self.mass is None) == (self.free_resonance is None):
            raise ParameterError("give exactly one of mass (kg) or free_resonance (Hz) for the probe")
        if self.mass is not None:
            set_(self, "mass", check_range("mass", self.mass, 1e-20, 1e-3, unit="kg"))
        else:
            set_(
                self,
                "free_resonance",
                check_range("free_resonance", self.free_resonance, 1.0, 1e9, unit="Hz"),
            )
        set_(self, "tip_mass", check_range("tip_mass", self.tip_mass, 0.0, 1e-3, unit="kg"))
        set_(self, "air_damping", check_range("air_damping", self.air_damping, 0.0, 1e9, unit="1/s"))

    # -- derived quantities ------------------------------------------------------------------
    @property
    def flexural_rigidity(self) -> float:
        """EI = k L³ / 3 (N·m²)."""
        return self.spring_constant * self.length**3 / 3.0

    @property
    def lever_mass(self) -> float:
        """Total lever mass m (kg), given or back-calculated from the free resonance."""
        if self.mass is not None:
            return self.mass
        omega = 2.0 * math.pi * self.free_resonance
        return BETA1_L**4 * self.flexural_rigidity / (self.length**3 * omega**2)

    @property
    def free_resonance_hz(self) -> float:
        """First free (clamped–free, no tip mass, undamped) resonance in Hz."""
        if self.free_resonance is not None:
            return self.free_resonance
        return BETA1_L**2 / (2.0 * math.pi) * math.sqrt(self.flexural_rigidity * self.length / self.lever_mass) / self.length**2

    @property
    def contact_position(self) -> float:
        """x_c = L − Δx (m)."""
        return self.length - self.tip_setback

    def gap(self, x, contact_position: float | None = None):
        """Lever–sample gap d(x) = H cos φ + (x_c − x) sin φ (Eq. S4), m; ``x`` in m, scalar or array.

        ``contact_position`` overrides x_c (the tip-at-end model m1 puts it at L).
        """
        xc = self.contact_position if contact_position is None else contact_position
        return self.tip_height * math.cos(self.tilt) + (xc - np.asarray(x, float)) * math.sin(self.tilt)

    def replace(self, **changes: Any) -> "Probe":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- lab units ---------------------------------------------------------------------------
    @classmethod
    def from_lab_units(cls, **fields: Any) -> "Probe":
        """Build a probe from lab-unit fields (see :data:`LAB_FIELDS`), e.g. ``length_um=225``."""
        unknown = sorted(set(fields) - set(LAB_FIELDS))
        if unknown:
            raise ParameterError(
                f"unknown probe field(s) {', '.join(unknown)}; valid fields: {', '.join(LAB_FIELDS)}"
            )
        kwargs: dict[str, Any] = {}
        for key, value in fields.items():
            attr, scale = LAB_FIELDS[key]
            if attr == "name":
                kwargs["name"] = str(value)
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"probe field {key} must be a number, got {value!r}")
            kwargs[attr] = float(value) * scale
        for required in ("length", "width", "tip_height", "tilt", "tip_setback", "spring_constant"):
            if required not in kwargs:
                names = [k for k, (a, _) in LAB_FIELDS.items() if a == required]
                raise ParameterError(f"probe is missing required field {names[0]}")
        return cls(**kwargs)

    def to_lab_units(self) -> dict[str, Any]:
        """The inverse of :meth:`from_lab_units` (mass given as given)."""
        out: dict[str, Any] = {"name": self.name}
        for key, (attr, scale) in LAB_FIELDS.items():
            if attr == "name":
                continue
            value = getattr(self, attr)
            if value is None:
                continue
            out[key] = value / scale
        return out


#: Lab-unit field name -> (attribute, factor to SI).
LAB_FIELDS: dict[str, tuple[str, float]] = {
    "name": ("name", 1.0),
    "length_um": ("length", 1e-6),
    "width_um": ("width", 1e-6),
    "tip_height_um": ("tip_height", 1e-6),
    "tilt_deg": ("tilt", math.pi / 180.0),
    "tip_setback_um": ("tip_setback", 1e-6),
    "spring_constant_n_per_m": ("spring_constant", 1.0),
    "mass_ng": ("mass", 1e-12),
    "free_resonance_khz": ("free_resonance", 1e3),
    "tip_mass_ng": ("tip_mass", 1e-12),
    "air_damping_per_s": ("air_damping", 1.0),
}

#: Built-in probes. ``multi75e-g`` is exactly Table S1 of the paper.
PRESETS: dict[str, dict[str, Any]] = {
    "multi75e-g": dict(
        name="multi75e-g",
        length_um=225.0,
        width_um=28.0,
        tip_height_um=12.0,
        tilt_deg=11.0,
        tip_setback_um=10.9,
        spring_constant_n_per_m=2.8,
        free_resonance_khz=75.0,
        tip_mass_ng=0.0,
        air_damping_per_s=100.0,
    ),
}


def preset(name: str) -> Probe:
    """A built-in probe by name (case-insensitive), e.g. ``preset("multi75e-g")``."""
    key = name.strip().lower()
    if key not in PRESETS:
        raise ParameterError(f"unknown probe preset {name!r}; available: {', '.join(sorted(PRESETS))}")
    return Probe.from_lab_units(**PRESETS[key])


def load_probe(path: str | Path) -> Probe:
    """Read a probe from a TOML file with lab-unit fields (optionally under a ``[probe]`` table)."""
    try:
        import tomllib  # Python ≥ 3.11
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read probe file {p}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"probe file {p} is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"probe file {p} is not valid TOML: {exc}") from None
    if "probe" in data and isinstance(data["probe"], dict):
        data = data["probe"]
    try:
        return Probe.from_lab_units(**data)
    except ParameterError as exc:
        raise ParameterError(f"{p}: {exc}") from None


def dump_probe(probe: Probe) -> str:
    """The probe as TOML text that :func:`load_probe` reads back."""
    lines = ["[probe]"]
    for key, value in probe.to_lab_units().items():
        lines.append(f'{key} = "{value}"' if isinstance(value, str) else f"{key} = {value!r}")
    return "\n".join(lines) + "\n"
