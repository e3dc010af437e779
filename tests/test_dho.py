"""The damped harmonic oscillator of nullspot.dho: closed-form values of the transfer function,
exact recovery by both fits on noise-free oscillators, the shared-pole fit of a sweep (exact on its
own model class, unbiased with a covering interval on noisy tunes whose background it does not
model, a drift followed), and bad input named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nullspot.dho import (damped_oscillator_from_two_frequencies, damped_oscillator_transfer,
                          fit_damped_oscillator, fit_shared_oscillator)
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


# --------------------------------------------------------------------------------------------
# one oscillator shared by every tune of a sweep


def _sweep(f0=384e3, q=250.0, drift=0.0, n=30, curvature=0.0):
    """Thirty tunes of one pole f0 + drift·x: residues crossing zero at x = 20 (a null), a
    complex background per tune with the curvature of a mirror pole −conj(R)/(f + conj f*) and of
    a mode 250 kHz above — outside the fit's model class, so the band must keep it negligible."""
    f = np.linspace(f0 - 60e3, f0 + 60e3, 1000)
    x = np.arange(n, dtype=float)
    rng = np.random.default_rng(7)
    A = (1 - x / 20) * 1e-3 * np.exp(0.3j)
    fk = f0 + drift * (x - 10.0) + curvature * (x - 10.0) ** 2
    clean = A[:, None] * damped_oscillator_transfer(f[None], fk[:, None], q)
    fs = f0 * (math.sqrt(1 - 1 / (4 * q * q)) + 0.5j / q)  # the oscillator's pole
    R = -A * f0**2 / (fs + np.conj(fs))  # its residue there
    clean += (-np.conj(R))[:, None] / (f[None] + np.conj(fs))  # a mirror pole at −conj(f*)
    B = 2e-3 * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    clean += B[:, None] * (f0 + 250e3) ** 2 / ((f0 + 250e3) ** 2 - f[None] ** 2)
    return f, x, clean


def test_shared_fit_recovers_a_noise_free_pole():
    """A noise-free sweep of the fit's own model class (oscillator + quadratic background): f0, Q
    and a drift of 2 Hz/µm to round-off, from starts 30 Hz and 10 % off."""
    f = np.linspace(354e3, 414e3, 1000)
    x = np.arange(30.0)
    t = (f - f.mean()) / 30e3
    A = (1 - x / 20) * 1e-3 * np.exp(0.3j)
    h = (A[:, None] * damped_oscillator_transfer(f[None], 384e3 + 2.0 * (x[:, None] - 7.0), 250.0)
         + 1e-3 + (2e-4 + 1e-4j) * t + 3e-5j * t**2)
    fit = fit_shared_oscillator(f, h, f0=384.03e3, q=275.0, positions=x)
    assert fit.q == pytest.approx(250.0, rel=1e-9)
    assert fit.drift_hz_per_position == pytest.approx(2.0, rel=1e-7)
    assert fit.frequency == pytest.approx(384e3 + 2.0 * (fit.position - 7.0), abs=1e-6)
    np.testing.assert_allclose(fit.model(f), h[fit.kept], rtol=0, atol=1e-12)


def test_shared_fit_is_unbiased_and_its_interval_covers():
    """200 noisy copies of :func:`_sweep` (σ = 2e-5 per component, peak SNR ≈ 10–600): the mean
    bias of f0 is within 3 standard errors of the mean (3 × se/√200), the 95 % interval covers
    0.92–0.98 of the runs (binomial ±0.015 each side of 0.95, 2 σ), and the scatter of the
    estimates matches the reported error to ±15 % (the standard deviation of 200 Gaussian
    draws is known to ±5 %; ±15 % is 3 of those)."""
    f0, q = 384e3, 250.0
    f, x, clean = _sweep(f0, q)
    est, se, qz = [], [], []
    for seed in range(200):
        r = np.random.default_rng(seed)
        h = clean + 2e-5 * (r.standard_normal(clean.shape) + 1j * r.standard_normal(clean.shape))
        fit = fit_shared_oscillator(f, h, f0=f0 + 20.0, q=q * 1.05, positions=x)
        est.append(fit.frequency)
        se.append(fit.frequency_se)
        qz.append((fit.q - q) / fit.q_se)
    est, se = np.array(est), np.array(se)
    z = (est - f0) / se
    assert abs(np.mean(est - f0)) < 3 * np.mean(se) / math.sqrt(200)
    assert 0.92 <= np.mean(np.abs(z) < 1.96) <= 0.98
    assert np.std(est, ddof=1) == pytest.approx(np.mean(se), rel=0.15)
    assert 0.92 <= np.mean(np.abs(np.array(qz)) < 1.96) <= 0.98


def test_shared_fit_band_removes_the_background_bias():
    """Noise-free :func:`_sweep`: the shared fit's f0 is within 0.01 Hz of the pole (the
    noisy test's standard error is ≈ 0.01 Hz: a bias below 1/10 of it), while each tune's own fit over the
    whole window with a linear background is off by more (the bias the band removes)."""
    f0, q = 384e3, 250.0
    f, x, clean = _sweep(f0, q)
    fit = fit_shared_oscillator(f, clean, f0=f0 + 20.0, q=q * 1.05, positions=x)
    assert abs(fit.frequency - f0) < 1e-3
    per_tune = [fit_damped_oscillator(f, h, conjugate=False).frequency - f0 for h in clean[:18]]
    assert max(abs(v) for v in per_tune) > 0.05


@pytest.mark.parametrize("curvature", [0.0, -0.02])
def test_shared_fit_follows_a_drift(curvature):
    """f0 drifting 1 Hz per position, straight or concave (−0.02 Hz per position², a stiffness
    growing linearly with travel): the local slope is measured and f0 at the reported position is
    the pole there, to 3 standard errors; χ²ᵣ ≈ 1. A shared fit without positions cannot describe
    the drift and says so through χ²ᵣ ≫ 1."""
    f0, q = 384e3, 250.0
    f, x, clean = _sweep(f0, q, drift=1.0, curvature=curvature)
    r = np.random.default_rng(3)
    h = clean + 2e-5 * (r.standard_normal(clean.shape) + 1j * r.standard_normal(clean.shape))
    fit = fit_shared_oscillator(f, h, f0=f0, q=q, positions=x, sigma=2e-5)
    d = fit.position - 10.0
    assert abs(fit.drift_hz_per_position - (1.0 + 2 * curvature * d)) < 3 * fit.drift_se
    assert abs(fit.frequency - (f0 + d + curvature * d * d)) < 3 * fit.frequency_se
    assert fit.chi2_reduced == pytest.approx(1.0, abs=0.1)
    still = fit_shared_oscillator(f, h, f0=f0, q=q, sigma=2e-5)
    assert still.chi2_reduced > 3


def test_shared_fit_bad_input():
    f = np.linspace(1e5, 2e5, 50)
    with pytest.raises(ParameterError, match="positive start values"):
        fit_shared_oscillator(f, np.ones((2, 50), complex), f0=-1.0, q=100.0)
    with pytest.raises(ParameterError, match="8 usable points"):
        fit_shared_oscillator(f, np.full((2, 50), np.nan, complex), f0=1.5e5, q=100.0)
    with pytest.raises(ParameterError, match="sigma of shape"):
        fit_shared_oscillator(f, np.ones((2, 50), complex), f0=1.5e5, q=100.0, sigma=np.ones(3))
