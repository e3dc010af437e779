"""Signed means of the two domains of one PFM image (the input of the domain contrast).

With the signed response of the two domain orientations s_A = P + E and s_B = −P + E (piezo part P
flips with the polarisation, the bias-dependent part E does not), the pixels of each domain,
away from the walls, are averaged as complex values projected on the image's dominant phase axis
(:mod:`.phase_axis`), signed so that s_A − s_B > 0.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .errors import AnalysisError
from .phase_axis import dominant_phase_axis, signed_projection
from .segmentation import wall_band

__all__ = ["domain_means"]


def domain_means(amplitude, phase_deg, mask, *, projection: str = "axis", wall_margin_px: int = 2):
    """Signed means of domains A (mask True) and B: ``(s_A, s_B, se_A, se_B, amp_A, amp_B)``.

    ``projection="axis"``: the complex pixel values projected on the image's dominant phase axis,
    signed so that s_A − s_B > 0 (P > 0 in domain A); ``"cos"``: amplitude·cos(phase) as stored.
    """
    amp = np.asarray(amplitude, float)
    z = amp * np.exp(1j * np.deg2rad(np.asarray(phase_deg, float)))
    band = wall_band(mask, wall_margin_px)
    mA = mask & ~band
    mB = ~mask & ~band
    if mA.sum() < 4 or mB.sum() < 4:
        raise AnalysisError("fewer than 4 pixels in a domain after excluding the walls")
    if projection == "axis":
        s = signed_projection(z, dominant_phase_axis(z))
        if np.nanmean(s[mA]) - np.nanmean(s[mB]) < 0:
            s = -s
    elif projection == "cos":
        s = z.real
    else:
        raise ParameterError(f"projection must be 'axis' or 'cos', got {projection!r}")
    sa, sb = s[mA], s[mB]
    sa, sb = sa[np.isfinite(sa)], sb[np.isfinite(sb)]
    return (float(np.mean(sa)), float(np.mean(sb)), float(np.std(sa, ddof=1) / math.sqrt(sa.size)),
            float(np.std(sb, ddof=1) / math.sqrt(sb.size)), float(np.nanmean(amp[mA])),
            float(np.nanmean(amp[mB])))
