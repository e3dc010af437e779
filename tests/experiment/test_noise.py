"""Tune noise (experiment/noise.py): the white floor and the signal-proportional part are measured
right on synthetic tunes of known noise, white data give no relative part, and the real sample
carries the ~0.65 % relative noise that explains most of its misfit (issue #10)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nullspot.dho import damped_oscillator_transfer
from nullspot.experiment.noise import relative_noise, tune_noise, white_sigma

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "laser_sweep_1000nN"
F0, Q = 358.4e3, 272.0
F = np.linspace(254.12e3, 449.19e3, 992)  # the real tunes' grid
BAND = (F0 - 5 * F0 / Q, F0 + 5 * F0 / Q)
SIGMA0 = 7e-12


def _tunes(seed: int, eps: float, n: int = 1) -> np.ndarray:
    """n tunes: DHO of peak 1.3e-8 (the real position-0 peak) + linear background, white σ0 + ε|H|."""
    rng = np.random.default_rng(seed)
    h = 1.3e-8 / Q * damped_oscillator_transfer(F, F0, Q) * np.exp(0.4j) + (2e-10 - 1e-10j) * (1 + (F - F0) / 1e5)
    out = []
    for _ in range(n):
        w = SIGMA0 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size))
        m = eps * h * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size))
        out.append(h + w + m)
    return np.array(out)


def test_white_floor_is_the_per_component_sigma():
    # the median-of-|d|² estimator over ~900 points: relative standard error ~4 %; 40 tunes → mean to ~1 %
    s = white_sigma(F, _tunes(1, 0.0, 40), BAND)
    assert abs(np.mean(s) / SIGMA0 - 1) < 0.03
    assert np.all(np.abs(s / SIGMA0 - 1) < 0.2)


def test_relative_noise_is_recovered_without_bias():
    # ε = 1 % (the real tunes' order): 67 points in the band, ~45 of them ε-dominated → ~10 % per tune;
    # the mean of 40 tunes is unbiased to ≤ 5 % (≈ 3 standard errors of the mean)
    tn = tune_noise(F, _tunes(2, 0.01, 40), BAND)
    assert abs(np.mean(tn.relative) / 0.01 - 1) < 0.05
    assert np.all(np.abs(tn.relative / 0.01 - 1) < 0.5)
    # per-point σ: the floor off the peak, ≈ ε|H| on it
    sig = tn.sigma()
    assert sig.shape == (40, tn.magnitude.shape[1])
    assert np.allclose(sig.min(axis=1), tn.floor, rtol=0.2) and np.all(sig.max(axis=1) > 10 * tn.floor)


def test_white_data_have_no_relative_noise_that_matters():
    # white data: ε̂ is 0, or so small that ε̂·|H| stays below the floor at the peak (it cannot
    # change the weights by more than √2)
    tn = tune_noise(F, _tunes(3, 0.0, 20), BAND)
    assert np.all(tn.relative * tn.magnitude.max(axis=1) < tn.floor)
    assert np.mean(tn.relative == 0) >= 0.3


def test_relative_noise_likelihood_prefers_zero_on_pure_floor():
    rng = np.random.default_rng(4)
    r = SIGMA0 * (rng.standard_normal(500) + 1j * rng.standard_normal(500))
    eps = relative_noise(r, np.full(500, 1e-9), SIGMA0, 0)
    assert eps * 1e-9 < 0.5 * SIGMA0


def test_virtual_instrument_relative_noise_is_measured_back():
    from nullspot.instrument.virtual import VirtualInstrument, realistic_config

    vi = VirtualInstrument(realistic_config(seed=5, relative_noise=0.01))
    vi.set_load(1000.0)
    vi.move_laser(0.0)
    t = vi.acquire_tune(*vi.config.tune_window_hz, vi.config.tune_points)
    f = np.asarray(t.frequency_hz, float)
    h = np.asarray(t.amplitude_v, float) * np.exp(1j * np.deg2rad(np.asarray(t.phase_deg, float)))
    peak = f[np.argmax(np.abs(h))]
    tn = tune_noise(f, h[None], (peak - 5 * peak / 272, peak + 5 * peak / 272))
    assert 0.006 < tn.relative[0] < 0.014  # ±40 %: one tune, ~45 ε-dominated points


def test_relative_noise_out_of_range_is_refused():
    from nullspot.errors import ParameterError
    from nullspot.instrument.virtual import realistic_config

    with pytest.raises(ParameterError, match="relative_noise"):
        realistic_config(relative_noise=-0.1)


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared real-instrument sample absent")
def test_real_tunes_carry_signal_proportional_noise():
    from nullspot.instrument.fit import load_sweep

    spec = load_sweep([SHARED])
    f, h = spec["frequency"].values, spec["response"].values
    tn = tune_noise(f, h, (357e3 - 5 * 1.32e3, 359e3 + 5 * 1.32e3))
    # measured 0.64–0.71 % on 2026-12-17; the floor 6.2–7.2 pm per component
    assert np.all((tn.relative > 0.003) & (tn.relative < 0.015)), tn.relative
    assert np.all((tn.floor > 5e-12) & (tn.floor < 9e-12)), tn.floor
    # at the peak it is ≥ 5× the floor: a white-noise χ² would call the data misfit
    assert np.all(tn.relative * tn.magnitude.max(axis=1) > 5 * tn.floor)
    assert math.isfinite(float(np.sum(tn.sigma())))
