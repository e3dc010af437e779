"""Observables of a 3-D response with the beam model's conventions: the core's own.

Fields are sampled on the top surface along the lever centre line (lever-normal displacement z and
its slope ∂z/∂x). D-NS = min |z| in x/L ∈ [0.8, 1] at f_CR (piezo drive), S-NS = min |z′| in
[0.05, 0.9] at f_CR, D-ESBS / S-ESBS the same under the electrostatic drive at 30 kHz. The null
search (:func:`nullspot.nulls.find_null`), the rebound (:func:`nullspot.nulls.rebound`) and the
result type (:class:`nullspot.nulls.OperatingPoints`, ``model="fem3d"``) are the beam model's, so
both models answer in one vocabulary; this module only re-exports them for ``nullspot.fem3d``.
"""

from __future__ import annotations

from ..nulls import DISPLACEMENT_WINDOW, QUASISTATIC_HZ, SLOPE_WINDOW, OperatingPoints, find_null, rebound

__all__ = ["DISPLACEMENT_WINDOW", "QUASISTATIC_HZ", "SLOPE_WINDOW", "OperatingPoints", "find_null", "rebound"]
