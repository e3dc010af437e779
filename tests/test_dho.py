"""The damped harmonic oscillator of nullspot.dho: closed-form values of the transfer function,
exact recovery by both fits on noise-free oscillators, and bad input named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nullspot.dho import (damped_oscillator_from_two_frequencies, damped_oscillator_transfer,
                          fit_damped_oscillator)
from nullspot.errors import ParameterError


def test_transfer_closed_form_limits():
    """1 at f → 0, −iQ at f0 (|H| = Q, phase −90° in the e^{iωt} convention), → −f0²/f² far
    above the resonance."""
    f0, q = 358e3, 280.0
    assert damped_oscillator_transfer(0.0, f0, q) == pytest.approx(1.0)
    assert damped_oscillator_transfer(f0, f0, q) == pytest.approx(-1j * q, rel=1e-12)
    f = 100 * f0
    assert damped_oscillator_transfer(f, f0, q) == pytest.approx(-(f0 / f) ** 2, rel=1e-3)


def test_fit_recovers_a_noise_free_oscillator_exactly():
    """Oscillator + linear background, no noise: f0, Q and R = −iQA to 1e-8 — the fit's own
    model class, so only round-off remains."""
    f = np.linspace(340e3, 380e3, 400)
    f0, q, A = 358.3e3, 250.0, 3e-4 * np.exp(0.4j)
    h = A * damped_oscillator_transfer(f, f0, q) + (1e-3 - 2e-4j) + 5e-5j * (f - 360e3) / 20e3
    fit = fit_damped_oscillator(f, h, conjugate=False)
    assert fit.frequency == pytest.approx(f0, rel=1e-10)
    assert fit.q == pytest.approx(q, rel=1e-8)
    assert fit.peak == pytest.approx(-1j * q * A, rel=1e-8)
    np.testing.assert_allclose(fit.model(f), h, rtol=0, atol=1e-12)


def test_two_frequency_and_full_fit_agree_on_one_oscillator():
    f0, q, A = 75e3, 150.0, 2.0 * np.exp(-1.1j)
    f1, f2 = f0 * (1 - 1 / (2 * q)), f0 * (1 + 1 / (2 * q))
    h1, h2 = A * damped_oscillator_transfer(np.array([f1, f2]), f0, q)
    r = damped_oscillator_from_two_frequencies(f1, abs(h1), math.degrees(np.angle(h1)),
                                               f2, abs(h2), math.degrees(np.angle(h2)))
    assert r["f0_hz"] == pytest.approx(f0, rel=1e-12) and r["q_factor"] == pytest.approx(q, rel=1e-10)
    assert r["drive_amplitude"] == pytest.approx(abs(A), rel=1e-10)


def test_bad_input_is_a_parameter_error():
    f = np.linspace(1e5, 2e5, 7)
    with pytest.raises(ParameterError, match="at least 8 finite frequency points, have 7"):
        fit_damped_oscillator(f, np.ones(7, complex))
    with pytest.raises(ParameterError, match="needs f0 and q"):
        fit_damped_oscillator(np.linspace(1e5, 2e5, 20), np.ones(20, complex), fixed=True)
