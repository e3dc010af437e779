"""The noise of a measured tune: a white floor, and a part that grows with the signal.

A fit is judged by its χ²ᵣ, so it needs the noise the data really carry, measured without the
model being judged. Two parts are measured per tune:

* **floor** σ0 (per real component, data units): white detector noise, from second differences
  away from the resonance (:func:`white_sigma`). On the real sweep in ``../shared/data/
  laser_sweep_1000nN/`` it agrees with the scatter about a smooth polynomial off resonance to
  ±5 %, with lag-1 autocorrelation ≤ 0.07: white.
* **relative** ε: noise proportional to the signal, σ(f) = √(σ0² + ε²|H(f)|²) per component.
  Real tunes carry it: about the most flexible single-mode description of a tune (a free damped
  oscillator + linear complex background, :func:`nullspot.dho.fit_damped_oscillator`) the
  residual of the shared sample is 3.5–10 σ0 within a line width of the peak and 0.6–1 % of |H|
  from 0 to 4 line widths out (amplitude and phase alike), i.e. multiplicative noise (drive,
  laser pointing, contact fluctuations during the sweep), not a lineshape the oscillator misses
  (that would not scale with |H| at every distance from the peak). ε is its maximum-likelihood value with σ0 held fixed
  (:func:`relative_noise`); white data give ε ≈ 0.

:class:`TuneNoise` holds both and the per-point σ a weighted fit uses. The free oscillator is a
different, more flexible model than the beam model being fitted, so a beam-model χ²ᵣ ≈ 1 against
this σ says the beam model describes each tune as well as a free resonance does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TuneNoise", "relative_noise", "tune_noise", "white_sigma"]

#: ε is searched in [EPS_MIN, EPS_MAX]; below EPS_MIN it is reported as 0 (white noise only)
EPS_MIN, EPS_MAX = 1e-4, 0.5


def white_sigma(frequency: np.ndarray, response: np.ndarray, exclude: tuple[float, float] | None = None) -> np.ndarray:
    """Per-tune white-noise σ (per real component) from second differences of the complex response.

    For white noise of variance σ² per component, n[i−1] − 2n[i] + n[i+1] has E|·|² = 12 σ²; a smooth
    signal contributes only its curvature, negligible off resonance. ``exclude`` (Hz) drops the band
    around the resonance. Robust: median of |d|² scaled by 1/ln 2 (|d|² is exponential for complex
    Gaussian noise).
    """
    f = np.asarray(frequency, float)
    h = np.atleast_2d(np.asarray(response, complex))
    d = h[:, :-2] - 2 * h[:, 1:-1] + h[:, 2:]
    keep = np.ones(f.size - 2, bool)
    if exclude is not None:
        keep &= (f[1:-1] < exclude[0]) | (f[1:-1] > exclude[1])
    if keep.sum() < 10:
        keep[:] = True
    m = np.median(np.abs(d[:, keep]) ** 2, axis=1) / math.log(2)
    return np.sqrt(m / 12.0)


def relative_noise(residual: np.ndarray, magnitude: np.ndarray, floor: float, n_parameters: int) -> float:
    """Maximum-likelihood ε of residuals r ~ CN(0, 2(σ0² + ε²|H|²)) with σ0 = ``floor`` fixed.

    ``n_parameters`` (real) were fitted to produce ``residual``: the squared residuals are scaled by
    n/(n − p) (p real parameters, n real residuals) so a white tune gives ε ≈ 0 rather than a small
    positive bias. ε below :data:`EPS_MIN` → 0.
    """
    from scipy.optimize import minimize_scalar

    r2 = np.abs(np.asarray(residual, complex)) ** 2 / 2.0  # per component
    m2 = np.abs(np.asarray(magnitude, float)) ** 2
    n = 2 * r2.size
    r2 = r2 * n / max(n - n_parameters, 1)
    s2 = float(floor) ** 2

    def nll(log_eps: float) -> float:
        v = s2 + math.exp(2 * log_eps) * m2
        return float(np.sum(np.log(v) + r2 / v))

    lo, hi = math.log(EPS_MIN), math.log(EPS_MAX)
    best = minimize_scalar(nll, bounds=(lo, hi), method="bounded", options={"xatol": 1e-3})
    # the likelihood at ε → 0 (white only) may beat the interior optimum
    if nll(lo) <= best.fun:
        return 0.0
    return float(math.exp(best.x))


@dataclass(frozen=True)
class TuneNoise:
    """Noise of each tune of a spectrogram: ``floor`` σ0 and ``relative`` ε (per tune), and the free
    oscillator's smooth |H| on the fitted frequencies (tune, frequency) the per-point σ uses."""

    floor: np.ndarray
    relative: np.ndarray
    magnitude: np.ndarray

    def sigma(self) -> np.ndarray:
        """σ per real component at every (tune, frequency): √(σ0² + ε²|H|²)."""
        return np.sqrt(self.floor[:, None] ** 2 + (self.relative[:, None] * self.magnitude) ** 2)


def tune_noise(frequency: np.ndarray, response: np.ndarray, band: tuple[float, float]) -> TuneNoise:
    """The :class:`TuneNoise` of every tune of ``response`` (tune, frequency) on the frequencies in
    ``band`` (Hz, the fitted window around the resonance): σ0 from outside the band, ε from the
    residual of a free damped oscillator + linear background fitted inside it."""
    from ..dho import fit_damped_oscillator

    f = np.asarray(frequency, float)
    h = np.atleast_2d(np.asarray(response, complex))
    floor = white_sigma(f, h, band)
    sel = (f >= band[0]) & (f <= band[1])
    fb = f[sel]
    eps = np.zeros(h.shape[0])
    mag = np.empty((h.shape[0], fb.size))
    for p in range(h.shape[0]):  # one small 2-parameter fit per tune (≤ 40 tunes)
        fit = fit_damped_oscillator(fb, h[p, sel])
        model = fit.model(fb)
        mag[p] = np.abs(model)
        # 2 nonlinear (f0, Q) + 3 complex linear (A, B0, B1) = 8 real parameters
        eps[p] = relative_noise(h[p, sel] - model, mag[p], float(floor[p]), 8)
    return TuneNoise(floor=floor, relative=eps, magnitude=mag)
