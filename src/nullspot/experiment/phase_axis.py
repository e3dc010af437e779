"""The dominant phase axis of complex PFM samples and the signed projection on it.

A response whose sign flips (across domains of opposite polarisation, or along the lever through
a null) keeps its phase up to 180°: its samples z lie on one axis of the complex plane. The axis
θ = ½ arg Σ z² (the doubled-angle mean, blind to the sign of each sample) and the signed
projection s = Re(z e^{−iθ}) turn such a response into a real signal that changes sign where the
response does. Used for the signed resonant peak (D-NS), the domain segmentation and the signed
domain means (D-ESBS).
"""

from __future__ import annotations

import numpy as np

__all__ = ["dominant_phase_axis", "signed_projection"]


def dominant_phase_axis(z) -> float:
    """θ = ½ arg Σ z² in radians (NaN samples ignored), defined up to a multiple of π."""
    return 0.5 * float(np.angle(np.nansum(np.asarray(z) ** 2)))


def signed_projection(z, axis: float) -> np.ndarray:
    """Re(z e^{−i·axis}): the samples as signed values along ``axis`` (radians)."""
    return (np.asarray(z) * np.exp(-1j * axis)).real
