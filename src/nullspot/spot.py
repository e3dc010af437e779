"""The laser spot a detector averages the lever's response over: one home for spot averaging.

A Gaussian intensity profile of 1/e² diameter d has σ = d/4. The signal detected with the spot
centred at x₀ is Σᵢ wᵢ F(x₀ + oᵢ) with wᵢ ∝ exp(−½ (oᵢ/σ)²), renormalised over the samples that
fall on the lever (light beyond the free end is not reflected). Used by the virtual instrument's
detector, the laser-misplacement study and the D-ESBS spot residual of contrast images.
"""

from __future__ import annotations

import numpy as np

__all__ = ["spot_offsets", "spot_sigma", "spot_weights"]


def spot_sigma(diameter: float) -> float:
    """σ of the Gaussian intensity profile of 1/e² diameter ``diameter`` (same unit): d/4."""
    return float(diameter) / 4.0


def spot_offsets(diameter: float, n: int = 21, reach: float = 2.5) -> np.ndarray:
    """``n`` equally spaced offsets from the spot centre out to ±``reach``·σ (unit of ``diameter``)."""
    return np.linspace(-reach, reach, n) * spot_sigma(diameter)


def spot_weights(offsets, diameter: float, on_lever=None) -> np.ndarray:
    """Normalised Gaussian weights of samples at ``offsets`` from the spot centre (last axis).

    ``on_lever`` (broadcastable boolean) zeroes samples that miss the lever before normalising.
    """
    w = np.exp(-0.5 * (np.asarray(offsets, float) / spot_sigma(diameter)) ** 2)
    if on_lever is not None:
        w = np.where(on_lever, w, 0.0)
    return w / w.sum(axis=-1, keepdims=True)
