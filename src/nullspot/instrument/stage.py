"""The laser-stage coordinate, one home: x(p) = L − origin + p.

A sweep records stage positions p (µm) whose zero is wherever the laser sat when the run started;
``origin`` is that zero's distance from the free end (µm), so a spot at stage position p sits at
x = L − origin + p from the clamp. The virtual instrument uses it to place its spot, fit-sweep to
map the model onto the measured positions and back.
"""

from __future__ import annotations

import numpy as np

__all__ = ["lever_position_m", "stage_position_um"]


def lever_position_m(length_m: float, origin_from_end_um: float, position_um):
    """x (m from the clamp) of stage position(s) ``position_um`` (µm)."""
    return length_m - origin_from_end_um * 1e-6 + np.asarray(position_um, float) * 1e-6


def stage_position_um(length_m: float, origin_from_end_um: float, x_m):
    """Stage position (µm) of lever position(s) ``x_m`` (m from the clamp): the inverse."""
    return (np.asarray(x_m, float) - length_m) * 1e6 + origin_from_end_um
