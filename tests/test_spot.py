"""The one spot-averaging home: normalised Gaussian weights with σ = d/4 (1/e² diameter d)."""

import math

import numpy as np
from scipy.stats import norm

from nullspot.spot import spot_offsets, spot_sigma, spot_weights


def test_weights_are_a_truncated_gaussian_of_sigma_d_over_4():
    d = 4.0
    offs = spot_offsets(d, 2001)
    w = spot_weights(offs, d)
    assert spot_sigma(d) == 1.0
    assert abs(w.sum() - 1) < 1e-12
    # variance of a normal truncated at ±2.5σ (closed form); the equal-weight sum counts both end
    # samples fully, an O(h·a²·φ(a)/Z) ≈ 3e-4 excess at h = 0.0025σ: tolerance 5e-4
    a = 2.5
    var = 1 - 2 * a * norm.pdf(a) / (2 * norm.cdf(a) - 1)
    assert abs(np.sum(w * offs**2) - var) < 5e-4
    # a linear field averages to its value at the centre
    assert abs(np.sum(w * (3.0 + 2.0 * offs)) - 3.0) < 1e-12


def test_samples_off_the_lever_carry_no_weight_and_the_rest_renormalise():
    offs = spot_offsets(1.0)
    on = offs <= 0
    w = spot_weights(offs[None, :], 1.0, on_lever=on[None, :])
    assert np.all(w[0, ~on] == 0)
    assert math.isclose(w.sum(), 1.0, rel_tol=1e-12)
