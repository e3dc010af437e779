"""Excitation channels (Table S2): sample displacement, tip force, body electrostatics, base motion.

The response is linear, so channels superpose; :meth:`Drive.channel` isolates one of them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ParameterError, check_range

if TYPE_CHECKING:
    from .probe import Probe

#: ε0 in F/m (CODATA 2018).
VACUUM_PERMITTIVITY = 8.8541878128e-12

#: Channel names in solver order; the amplitude of each is given by :meth:`Drive.amplitudes`.
CHANNELS: tuple[str, ...] = ("d1", "d2", "f0", "electrostatic", "u0", "f0_lateral")
CHANNEL_UNITS: dict[str, str] = {"d1": "m", "d2": "m", "f0": "N", "electrostatic": "V^2", "u0": "m",
                                 "f0_lateral": "N"}


def electrostatic_line_load(probe: "Probe", x, contact_position: float | None = None,
                            width_ratio: float = 1.0):
    """Body-electrostatic line load q(x) per unit εr·V_AC·ΔV (Eq. S4), N/m per V².

    q(x) = −cos φ · ε0 · w_eff / d(x)² with the gap d(x) of :meth:`Probe.gap`; ``x`` in m (scalar
    or array), ``contact_position`` overrides x_c, ``width_ratio`` = w_eff/w (the overhang's
    w_oh/w). Multiply by :attr:`Drive.electrostatic_product` for the load of a drive.
    """
    d = probe.gap(x, contact_position)
    return -math.cos(probe.tilt) * VACUUM_PERMITTIVITY * probe.width * width_ratio / d**2


def unit_amplitudes(name: str, value: float = 1.0) -> np.ndarray:
    """Amplitude vector (in :data:`CHANNELS` order) with only channel ``name`` set."""
    if name not in CHANNELS:
        raise ParameterError(f"unknown drive channel {name!r}; channels: {', '.join(CHANNELS)}")
    a = np.zeros(len(CHANNELS))
    a[CHANNELS.index(name)] = value
    return a


@dataclass(frozen=True)
class Drive:
    """AC excitation amplitudes.

    - ``sample_normal`` [d1] normal surface displacement under the tip (piezo drive), m.
    - ``sample_lateral`` [d2] lateral surface displacement, m.
    - ``tip_force`` [f0] local force on the apex along the sample normal (e.g. local
      electrostatics), N.
    - ``ac_voltage`` [V_AC] and ``potential_difference`` [ΔV = V_DC − V_CPD], V: the body
      electrostatic load q(x) = −cos φ ε0 εr V_AC ΔV w_eff/d(x)² on both segments (Eq. S4).
    - ``relative_permittivity`` [εr] of the gap medium.
    - ``overhang_width_ratio`` [w_oh/w] electrostatic width of the overhang relative to w.
    - ``base_displacement`` [u0] displacement of the clamped base perpendicular to the lever
      (acoustic excitation), m. Reported z is the absolute displacement.
    - ``tip_lateral_force`` local force on the apex along the sample tangent t (e.g. an AC
      friction force that reverses with scan direction), N.
    """

    sample_normal: float = 0.0
    sample_lateral: float = 0.0
    tip_force: float = 0.0
    ac_voltage: float = 0.0
    potential_difference: float = 0.0
    relative_permittivity: float = 1.0
    overhang_width_ratio: float = 1.0
    base_displacement: float = 0.0
    tip_lateral_force: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("sample_normal", "sample_lateral", "tip_force", "ac_voltage",
                     "potential_difference", "base_displacement", "tip_lateral_force"):
            set_(self, name, check_range(name, getattr(self, name)))
        set_(self, "relative_permittivity",
             check_range("relative_permittivity", self.relative_permittivity, 0.0, None, low_inclusive=False))
        set_(self, "overhang_width_ratio",
             check_range("overhang_width_ratio", self.overhang_width_ratio, 0.0, None))

    # -- presets (Table S2) ------------------------------------------------------------------
    @classmethod
    def piezo(cls, amplitude: float = 3e-12, **kwargs: Any) -> "Drive":
        """Local piezoelectric drive: surface displacement d1 (default 3 pm, Table S2)."""
        return cls(sample_normal=amplitude, **kwargs)

    @classmethod
    def body_electrostatic(cls, ac_voltage: float = 1.0, potential_difference: float = 1.0,
                           **kwargs: Any) -> "Drive":
        """Distributed body-electrostatic load only (default V_AC = ΔV = 1 V, Fig. 2 of Table S2)."""
        return cls(ac_voltage=ac_voltage, potential_difference=potential_difference, **kwargs)

    @property
    def electrostatic_product(self) -> float:
        """εr·V_AC·ΔV, V² — the factor that scales the body load."""
        return self.relative_permittivity * self.ac_voltage * self.potential_difference

    def amplitudes(self) -> tuple[float, ...]:
        """Amplitudes in :data:`CHANNELS` order (electrostatic as εr·V_AC·ΔV)."""
        return (self.sample_normal, self.sample_lateral, self.tip_force,
                self.electrostatic_product, self.base_displacement, self.tip_lateral_force)

    @property
    def is_zero(self) -> bool:
        """True when no channel is driven."""
        return not any(self.amplitudes())

    def channel(self, name: str) -> "Drive":
        """A drive with only channel ``name`` kept (see :data:`CHANNELS`)."""
        if name not in CHANNELS:
            raise ParameterError(f"unknown drive channel {name!r}; channels: {', '.join(CHANNELS)}")
        keep = {
            "d1": ("sample_normal",),
            "d2": ("sample_lateral",),
            "f0": ("tip_force",),
            "electrostatic": ("ac_voltage", "potential_difference"),
            "u0": ("base_displacement",),
            "f0_lateral": ("tip_lateral_force",),
        }[name]
        zeroed = {f: 0.0 for f in ("sample_normal", "sample_lateral", "tip_force", "ac_voltage",
                                   "potential_difference", "base_displacement", "tip_lateral_force")
                  if f not in keep}
        return dataclasses.replace(self, **zeroed)

    def __add__(self, other: "Drive") -> "Drive":
        """Superpose two drives (electrostatic product must come from one of them)."""
        if not isinstance(other, Drive):
            return NotImplemented
        if self.electrostatic_product and other.electrostatic_product:
            raise ParameterError("cannot add two electrostatic drives; set V_AC·ΔV once")
        es = self if self.electrostatic_product else other
        return Drive(
            sample_normal=self.sample_normal + other.sample_normal,
            sample_lateral=self.sample_lateral + other.sample_lateral,
            tip_force=self.tip_force + other.tip_force,
            ac_voltage=es.ac_voltage,
            potential_difference=es.potential_difference,
            relative_permittivity=es.relative_permittivity,
            overhang_width_ratio=es.overhang_width_ratio,
            base_displacement=self.base_displacement + other.base_displacement,
            tip_lateral_force=self.tip_lateral_force + other.tip_lateral_force,
        )
