"""The laser spot a detector averages the lever's response over: one home for spot averaging.

A Gaussian intensity profile of 1/e² diameter d has σ = d/4. The signal detected with the spot
centred at x₀ is Σᵢ wᵢ F(x₀ + oᵢ) with wᵢ ∝ exp(−½ (oᵢ/σ)²), renormalised over the samples that
fall on the lever (light beyond the free end is not reflected). Used by the virtual instrument's
detector, the laser-misplacement study and the D-ESBS spot residual of contrast images.
"""

from __future__ import annotations

import numpy as np

__all__ = ["lever_coverage", "spot_offsets", "spot_sigma", "spot_weights"]


def spot_sigma(diameter: float) -> float:
    """σ of the Gaussian intensity profile of 1/e² diameter ``diameter`` (same unit): d/4."""
    return float(diameter) / 4.0


def spot_offsets(diameter: float, n: int = 21, reach: float = 2.5) -> np.ndarray:
    """``n`` equally spaced offsets from the spot centre out to ±``reach``·σ (unit of ``diameter``)."""
    return np.linspace(-reach, reach, n) * spot_sigma(diameter)


def spot_weights(offsets, diameter: float, on_lever=None) -> np.ndarray:
    """Normalised Gaussian weights of samples at ``offsets`` from the spot centre (last axis).

    ``on_lever`` (broadcastable boolean, or the fraction in [0, 1] of each sample's share of the
    spot that falls on the lever) scales the samples before normalising: 0 for a sample that
    misses the lever.
    """
    w = np.exp(-0.5 * (np.asarray(offsets, float) / spot_sigma(diameter)) ** 2)
    if on_lever is not None:
        w = w * np.asarray(on_lever, float)
    return w / w.sum(axis=-1, keepdims=True)


def lever_coverage(points, length: float, spacing: float) -> np.ndarray:
    """Fraction of each spot sample's cell (width ``spacing``, centred on the sample) that lies on
    the lever [0, ``length``], smoothed to C¹ (3c² − 2c³ of the linear fraction c).

    The weight of a sample crossing the free end (or the clamp) then goes to zero continuously: the
    detected signal is a continuous, once-differentiable function of the spot position, as the
    integral over the truncated spot is, instead of jumping each time a sample leaves the lever
    (a fit that moves the stage origin would otherwise see a staircase of χ², issue #10).
    """
    p = np.asarray(points, float)
    c = np.clip(np.minimum(length - p, p) / spacing + 0.5, 0.0, 1.0)
    return c * c * (3.0 - 2.0 * c)
