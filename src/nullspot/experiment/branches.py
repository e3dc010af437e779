"""Per-position resonance (complex DHO fit) and antiresonance of a spectrogram.

Each tune is fitted with the damped harmonic oscillator + linear complex background of
:func:`nullspot.dho.fit_damped_oscillator`; the resonant peak R = −i Q A gives the resonant
amplitude |R| and phase arg R at every position.

The antiresonance is the minimum of the fitted |H| strictly inside the window and next to the
resonance, accepted when it is at most ``depth_max`` of the background there and the data show
it too; otherwise it is reported absent with the reason (outside the window, too shallow, …).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ..dho import DampedOscillatorFit, fit_damped_oscillator
from ..errors import ParameterError
from .errors import AnalysisError

__all__ = ["fit_branches"]


def _fit(f, h, position: float, **kw) -> DampedOscillatorFit:
    """The DHO fit of one position; input it cannot use → :class:`AnalysisError` naming it."""
    try:
        return fit_damped_oscillator(f, h, **kw)
    except ParameterError as exc:
        raise AnalysisError(f"position {position:g} µm: {exc}") from None


def _antiresonance(fit: DampedOscillatorFit, f: np.ndarray, amp: np.ndarray, depth_max: float, edge_bins: int):
    """(frequency, se, depth, status) of the antiresonance next to the resonance."""
    fine = np.linspace(f[0], f[-1], max(4 * f.size, 2000))
    m = np.abs(fit.model(fine))
    bg = np.abs(fit.background(fine))
    i_res = int(np.argmin(np.abs(fine - fit.frequency)))
    # local minima of |H| on either side of the resonance, nearest one first
    loc = np.flatnonzero((m[1:-1] < m[:-2]) & (m[1:-1] <= m[2:])) + 1
    if loc.size == 0:
        left_edge = m[0] < m[1]
        return math.nan, math.nan, math.nan, ("outside window (below)" if left_edge and m[0] < m[-1]
                                              else "outside window (above)" if m[-1] < m[-2]
                                              else "absent")
    k = loc[np.argmin(np.abs(loc - i_res))]
    fa = float(fine[k])
    depth = float(m[k] / bg[k]) if bg[k] > 0 else math.nan
    df = float(np.median(np.diff(f)))
    if fa - f[0] < edge_bins * df or f[-1] - fa < edge_bins * df:
        side = "below" if fa - f[0] < edge_bins * df else "above"
        return math.nan, math.nan, depth, f"outside window ({side})"
    if not depth <= depth_max:
        return math.nan, math.nan, depth, f"too shallow (|H|min/background = {depth:.2f})"
    # the data must show the dip: median amplitude in ±2 bins below depth_max × background
    j = int(np.argmin(np.abs(f - fa)))
    sl = slice(max(j - 2, 0), j + 3)
    bg_here = float(np.abs(fit.background(np.array([fa])))[0])
    data_depth = float(np.median(amp[sl]) / bg_here) if bg_here > 0 else math.nan
    if not data_depth <= max(depth_max, 0.75):
        return math.nan, math.nan, depth, f"not seen in the data (amplitude/background = {data_depth:.2f})"
    # standard error: noise moves the zero of H by δf ≈ rms / |dH/df|
    dh = np.gradient(fit.model(fine), fine)
    se = float(fit.rms_residual / max(abs(dh[k]), 1e-300))
    return fa, max(se, 1e-3 * df), depth, "found"


def fit_branches(
    spec: xr.Dataset,
    *,
    snr_min: float = 5.0,
    depth_max: float = 0.5,
    edge_bins: int = 3,
) -> xr.Dataset:
    """Resonance and antiresonance at every position of a spectrogram.

    Returns a Dataset on ``position`` with ``resonance_hz`` (+ ``_se``), ``q_factor`` (+ ``_se``),
    ``resonant_amplitude`` (+ ``_se``, data units), ``resonant_phase_deg`` (+ ``_se``),
    ``peak_re``/``peak_im`` (complex resonant peak R) and ``peak_cov`` (2×2), ``resonance_valid``
    (resonant amplitude ≥ ``snr_min`` standard errors: f0, Q measured), ``resonance_fixed``
    (where it was not, the linear coefficients are refitted with f0, Q interpolated from the valid
    positions), ``antiresonance_hz`` (+ ``_se``; NaN where absent), ``antiresonance_status``
    (``found``, ``outside window (below|above)``, ``too shallow …``, …),
    ``antiresonance_depth``, ``rms_residual``.
    """
    f = spec["frequency"].values
    pos = spec["position"].values
    H = spec["response"].values
    amp = spec["amplitude"].values
    n = pos.size
    fits: list[DampedOscillatorFit] = []
    # one phase convention for the sweep, decided on the position with the tallest peak
    ratio = np.max(amp, axis=1) / np.maximum(np.median(amp, axis=1), 1e-300)
    ref = int(np.argmax(ratio))
    conj = _fit(f, H[ref], pos[ref]).conjugate
    for k in range(n):
        fits.append(_fit(f, H[k], pos[k], conjugate=conj))
    valid = np.array([ft.snr >= snr_min and f[0] <= ft.frequency <= f[-1] and ft.q > 1
                      for ft in fits])
    fixed = np.zeros(n, bool)
    if valid.sum() >= 1 and (~valid).any():
        fv = np.array([ft.frequency for ft in fits])[valid]
        qv = np.array([ft.q for ft in fits])[valid]
        for k in np.flatnonzero(~valid):
            f0 = float(np.interp(pos[k], pos[valid], fv))
            q0 = float(np.exp(np.interp(pos[k], pos[valid], np.log(qv))))
            fits[k] = _fit(f, H[k], pos[k], f0=f0, q=q0, fixed=True, conjugate=conj)
            fixed[k] = True
    ar = [_antiresonance(ft, f, amp[k], depth_max, edge_bins) for k, ft in enumerate(fits)]

    def col(attr, only_valid=False):
        v = np.array([getattr(ft, attr) for ft in fits], float)
        return np.where(valid, v, np.nan) if only_valid else v

    units = spec["amplitude"].attrs.get("units", "")
    ds = xr.Dataset(
        {
            "resonance_hz": ("position", col("frequency", True), {"units": "Hz"}),
            "resonance_hz_se": ("position", col("frequency_se", True), {"units": "Hz"}),
            "q_factor": ("position", col("q", True), {"units": "1"}),
            "q_factor_se": ("position", col("q_se", True), {"units": "1"}),
            "resonant_amplitude": ("position", col("amplitude"), {"units": units}),
            "resonant_amplitude_se": ("position", col("amplitude_se"), {"units": units}),
            "resonant_phase_deg": ("position", col("phase_deg"), {"units": "deg"}),
            "resonant_phase_se_deg": ("position", col("phase_se_deg"), {"units": "deg"}),
            "peak_re": ("position", np.array([ft.peak.real for ft in fits]), {"units": units}),
            "peak_im": ("position", np.array([ft.peak.imag for ft in fits]), {"units": units}),
            "peak_cov": (("position", "component", "component2"),
                         np.stack([ft.peak_cov for ft in fits])),
            "resonance_valid": ("position", valid),
            "resonance_fixed": ("position", fixed),
            "model_hz": ("position", col("frequency"), {"units": "Hz",
                         "note": "f0 used by the model (interpolated where resonance_fixed)"}),
            "model_q": ("position", col("q")),
            "antiresonance_hz": ("position", np.array([a[0] for a in ar], float), {"units": "Hz"}),
            "antiresonance_hz_se": ("position", np.array([a[1] for a in ar], float), {"units": "Hz"}),
            "antiresonance_depth": ("position", np.array([a[2] for a in ar], float), {"units": "1"}),
            "antiresonance_status": ("position", np.array([a[3] for a in ar], object)),
            "rms_residual": ("position", col("rms_residual"), {"units": units}),
        },
        coords={"position": spec["position"]},
    )
    ds.attrs["window_hz"] = [float(f[0]), float(f[-1])]
    ds.attrs["snr_min"] = snr_min
    ds.attrs["phase_convention"] = "phase rises through resonance" if conj else "phase falls through resonance"
    return ds
