"""A measured length with its uncertainty."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Measurement:
    """``value`` ± ``error`` in ``unit`` (µm or deg); ``error_px`` is the pixel-level error it came from."""

    value: float
    error: float
    error_px: float | None = None
    unit: str = "um"

    @classmethod
    def from_px(cls, value_px: float, error_px: float, scale_um_per_px: float) -> "Measurement":
        """A measurement in µm from a value and its error in pixels at ``scale_um_per_px``."""
        return cls(value_px * scale_um_per_px, error_px * scale_um_per_px, error_px)

    def __format__(self, spec: str) -> str:
        spec = spec or ".2f"
        unit = {"um": " µm", "deg": "°"}.get(self.unit, f" {self.unit}")
        return f"{self.value:{spec}} ± {self.error:{spec}}{unit}"

    def as_dict(self, key: str) -> dict[str, float]:
        """``{key_um: value, key_err_um: error}`` (or ``_deg``) for JSON output."""
        suffix = "deg" if self.unit == "deg" else "um"
        out = {f"{key}_{suffix}": round(self.value, 6), f"{key}_err_{suffix}": round(self.error, 6)}
        if self.error_px is not None:
            out[f"{key}_err_px"] = round(self.error_px, 4)
        return out


def hypot_px(*errors: float) -> float:
    return math.sqrt(sum(e * e for e in errors))
