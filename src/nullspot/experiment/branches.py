"""Per-position resonance (complex DHO fit) and antiresonance of a spectrogram.

Each tune is fitted with the damped harmonic oscillator + linear complex background of
:func:`nullspot.dho.fit_damped_oscillator`; the resonant peak R = −i Q A gives the resonant
amplitude |R| and phase arg R at every position.

The antiresonance is the minimum of the fitted |H| strictly inside the window and next to the
resonance, accepted when it is at most ``depth_max`` of the background there and the data show
it too; otherwise it is reported absent with the reason (outside the window, too shallow, …).

Outlier resistance (one corrupted sample must not re-wire a sweep):

* **spikes**: a sample far from the median of its ±3 neighbours — more than ``spike_ratio``
  times farther than the second-farthest neighbour and more than ``spike_sigma`` noise standard
  deviations — is an isolated spike (a resonance or antiresonance spreads over several bins, a
  spike does not); it is excluded from the fits and named (file, sample, frequency) in a
  :class:`DataWarning`.
* **phase convention** (phase rising or falling through the resonance): the five positions with
  the tallest peaks are fitted with both conventions free and the sweep takes the majority of
  those whose resonance is measured, not the choice of the single tallest one; positions that
  disagree are named in a warning, and every position is fitted with the consensus.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from ..dho import DampedOscillatorFit, fit_damped_oscillator, fit_shared_oscillator, shared_fit_band
from ..errors import ParameterError
from .errors import AnalysisError, DataWarning

__all__ = ["CHI2_REDUCED_MAX", "CONTACT_RESONANCE_ATTRS", "contact_resonance", "find_spikes", "fit_branches"]

#: ``fit_branches``' attrs holding the sweep's contact resonance (:func:`contact_resonance`)
CONTACT_RESONANCE_ATTRS = ("f_cr_hz", "f_cr_se_hz", "f_cr_q", "f_cr_q_se", "f_cr_position_um",
                           "f_cr_drift_hz_per_um", "f_cr_drift_se_hz_per_um", "f_cr_chi2_reduced",
                           "f_cr_band_hz", "f_cr_note")
#: χ²ᵣ of the shared-pole fit above which the note says the model does not describe the sweep (the
#: error is scaled by √χ²ᵣ either way); with ≥ 1000 degrees of freedom a correct model stays
#: within 1 ± 0.1 (χ²ᵣ's standard deviation is √(2/dof) ≤ 0.045)
CHI2_REDUCED_MAX = 1.5

_SPIKE_NEIGHBOURS = np.array([-3, -2, -1, 1, 2, 3])
_VOTERS = 5  # positions (the tallest peaks) that vote on the sweep's phase convention


def find_spikes(response: np.ndarray, *, spike_ratio: float = 3.0, spike_sigma: float = 10.0) -> np.ndarray:
    """Isolated outlier samples of one complex tune (bool mask, True = spike).

    Sample k is a spike when its distance to the (component-wise) median m_k of its ±3
    neighbours exceeds ``spike_ratio`` times the second-largest neighbour distance |h_j − m_k|
    (a resonance peak or antiresonance dip moves several neighbours with it: on the real sample
    and the solver's sweeps this ratio stays below 0.6) and ``spike_sigma`` times the noise
    standard deviation (robust, from the median absolute first difference). The second-largest
    distance tolerates a pair of adjacent spikes.
    """
    h = np.asarray(response, complex)
    n = h.size
    if n < 2 * _SPIKE_NEIGHBOURS.max() + 1:
        return np.zeros(n, bool)
    finite = np.isfinite(h)
    hh = np.where(finite, h, 0.0)
    idx = np.clip(np.arange(n)[:, None] + _SPIKE_NEIGHBOURS[None, :], 0, n - 1)
    nb = hh[idx]
    med = np.median(nb.real, axis=1) + 1j * np.median(nb.imag, axis=1)
    dist = np.abs(hh - med)
    spread = np.sort(np.abs(nb - med[:, None]), axis=1)[:, -2]
    sigma = 1.4826 * np.median(np.abs(np.diff(hh))) / math.sqrt(2.0)
    return finite & (dist > spike_ratio * spread) & (dist > spike_sigma * max(sigma, 1e-300))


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
    data_depth = float(np.nanmedian(amp[sl]) / bg_here) if bg_here > 0 else math.nan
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
    spike_ratio: float = 3.0,
    spike_sigma: float = 10.0,
) -> xr.Dataset:
    """Resonance and antiresonance at every position of a spectrogram.

    Returns a Dataset on ``position`` with ``resonance_hz`` (+ ``_se``), ``q_factor`` (+ ``_se``),
    ``resonant_amplitude`` (+ ``_se``, data units), ``resonant_phase_deg`` (+ ``_se``),
    ``peak_re``/``peak_im`` (complex resonant peak R) and ``peak_cov`` (2×2), ``resonance_valid``
    (resonant amplitude ≥ ``snr_min`` standard errors: f0, Q measured), ``resonance_fixed``
    (where it was not, the linear coefficients are refitted with f0, Q interpolated from the valid
    positions), ``antiresonance_hz`` (+ ``_se``; NaN where absent), ``antiresonance_status``
    (``found``, ``outside window (below|above)``, ``too shallow …``, …),
    ``antiresonance_depth``, ``rms_residual``, ``spike_count`` (samples excluded as spikes,
    :func:`find_spikes`). ``attrs["phase_votes_rising"]``/``["phase_votes_falling"]``: votes of the tallest
    peaks for each convention. Spikes and outvoted positions are reported as :class:`DataWarning`.
    """
    f = spec["frequency"].values
    pos = spec["position"].values
    H = np.array(spec["response"].values, complex)
    amp = np.array(spec["amplitude"].values, float)
    n = pos.size
    sources = list(spec.attrs.get("sources", [])) or [""] * n
    spikes = np.stack([find_spikes(h, spike_ratio=spike_ratio, spike_sigma=spike_sigma) for h in H]) \
        if n else np.zeros((0, f.size), bool)
    # a narrow feature of the instrument (an under-sampled peak, a pickup line) sits at the same
    # frequency in several tunes; a corrupted sample does not: keep candidates that recur within
    # ±2 bins in another position
    if n > 1:
        near = np.zeros_like(spikes)
        for shift in range(-2, 3):
            near |= np.roll(spikes, shift, axis=1)
        spikes &= (near.sum(axis=0)[None, :] - near) == 0
    for k in np.flatnonzero(spikes.any(axis=1)):
        name = Path(sources[k]).name if k < len(sources) and sources[k] else f"position {pos[k]:g} µm"
        items = ", ".join(f"sample {i} ({f[i]:.6g} Hz, |H| = {abs(H[k, i]):.3g} against "
                          f"{np.median(np.abs(H[k, max(i - 3, 0):i + 4])):.3g} around it)"
                          for i in np.flatnonzero(spikes[k])[:5])
        more = spikes[k].sum() - 5
        warnings.warn(f"{name} (position {pos[k]:g} µm): spike at {items}"
                      f"{f' and {more} more' if more > 0 else ''}; excluded from the fit",
                      DataWarning, stacklevel=2)
    H[spikes] = np.nan
    amp[spikes] = np.nan
    # one phase convention for the sweep: the majority vote of the tallest peaks (not the one
    # tallest, which a single corrupted tune could be), then every position fitted with it
    ratio = np.nanmax(amp, axis=1) / np.maximum(np.nanmedian(amp, axis=1), 1e-300)
    candidates = np.argsort(-ratio, kind="stable")[:_VOTERS]
    free = {int(k): _fit(f, H[k], pos[k]) for k in candidates}

    def measured(ft) -> bool:  # a resonance resolved inside the window
        return ft.snr >= snr_min and f[0] <= ft.frequency <= f[-1] and ft.q > 1

    voters = [k for k, ft in free.items() if measured(ft)] or list(free)
    rise = [k for k in voters if free[k].conjugate]
    fall = [k for k in voters if not free[k].conjugate]
    n_rise, n_fall = len(rise), len(fall)
    if n_rise == n_fall:  # tie: the summed signal-to-noise of each side decides
        conj = sum(free[k].snr for k in rise) > sum(free[k].snr for k in fall)
    else:
        conj = n_rise > n_fall
    outvoted = [k for k in (fall if conj else rise)]
    if outvoted:
        warnings.warn("phase convention outvoted at position(s) "
                      + ", ".join(f"{pos[k]:g} µm" for k in outvoted)
                      + f" ({max(n_rise, n_fall)} of {n_rise + n_fall} tallest peaks agree); "
                      "fitted with the sweep's convention", DataWarning, stacklevel=2)
    fits: list[DampedOscillatorFit] = [
        free[k] if k in free and free[k].conjugate == conj else _fit(f, H[k], pos[k], conjugate=conj)
        for k in range(n)]
    valid = np.array([measured(ft) for ft in fits])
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
    shared = contact_resonance(f, H, pos, fits, valid, conj)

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
            "spike_count": ("position", spikes.sum(axis=1).astype(int)),
        },
        coords={"position": spec["position"]},
    )
    ds.attrs["window_hz"] = [float(f[0]), float(f[-1])]
    ds.attrs["snr_min"] = snr_min
    ds.attrs["phase_votes_rising"] = n_rise
    ds.attrs["phase_votes_falling"] = n_fall
    ds.attrs["phase_convention"] = "phase rises through resonance" if conj else "phase falls through resonance"
    ds.attrs.update(shared)
    return ds


def contact_resonance(frequency: np.ndarray, response: np.ndarray, positions: np.ndarray,
                      fits: list[DampedOscillatorFit], valid: np.ndarray, conjugate: bool) -> dict:
    """The sweep's contact resonance f_CR: one pole fitted jointly to every tune
    (:func:`nullspot.dho.fit_shared_oscillator`), weighted by each tune's noise.

    f_CR is the modulus |f*| of the damped mode's complex eigenfrequency (the oscillator's f0, the
    same at every laser position), not the frequency of the largest |z|, which lies ≈ f0/(4Q²)
    lower and moves with the position. Start values and band: the median f0 and Q of the
    positions whose resonance is measured (``valid``), the band :func:`nullspot.dho.shared_fit_band`
    round the 10th and 90th percentiles of their f0 (room for a drift, not for the outliers of
    tunes next to the null). Noise: σ = √(σ0² + ε²|H|²) per point
    (:class:`nullspot.experiment.noise.TuneNoise`), σ0 of each tune from its second differences
    outside the band, ε (maximum likelihood) from the residual of the tune's own free oscillator in
    ``fits``. Returns the :data:`CONTACT_RESONANCE_ATTRS` (NaN and a note when no
    position has a measured resonance or the fit fails); ``f_cr_position_um`` is where along the
    sweep f_CR holds (where the drifting pole is best known) and ``f_cr_drift_hz_per_um`` the
    drift's local slope there; ``f_cr_chi2_reduced`` ≫ 1 says one drifting pole does not describe the
    sweep (the errors are scaled by it).
    """
    from .noise import TuneNoise, relative_noise, white_sigma

    out = {k: math.nan for k in CONTACT_RESONANCE_ATTRS}
    out["f_cr_band_hz"] = [math.nan, math.nan]
    out["f_cr_note"] = ""
    if not np.any(valid):
        out["f_cr_note"] = "no position with a measured resonance"
        return out
    f0v = np.array([ft.frequency for ft in fits])[valid]
    qv = np.array([ft.q for ft in fits])[valid]
    f0, q = float(np.median(f0v)), float(np.median(qv))
    lo, hi = np.quantile(f0v, [0.1, 0.9])
    band = shared_fit_band(frequency, float(lo), float(hi), q)
    sel = (frequency >= band[0]) & (frequency <= band[1])
    try:
        floor = white_sigma(frequency, np.where(np.isfinite(response), response, 0.0), band)
        # ε of each tune about its own free oscillator (the reference TuneNoise documents), not about
        # the shared pole: a sweep the shared pole does not describe must show it in χ²ᵣ, not in ε
        fb = frequency[sel]
        free = np.array([ft.model(fb) for ft in fits])
        resid = response[:, sel] - free
        ok = np.isfinite(resid)
        eps = np.array([relative_noise(r[m], np.abs(mm[m]), float(s0), 8)
                        for r, mm, m, s0 in zip(resid, free, ok, floor)])
        sigma = np.ones(response.shape)
        sigma[:, sel] = TuneNoise(floor=np.maximum(floor, 1e-300), relative=eps, magnitude=np.abs(free)).sigma()
        fit = fit_shared_oscillator(frequency, response, f0=f0, q=q, positions=positions, sigma=sigma,
                                    conjugate=conjugate, band_hz=band)
    except (ParameterError, np.linalg.LinAlgError, ValueError) as exc:
        out["f_cr_note"] = f"shared-pole fit failed: {exc}"
        return out
    out.update({"f_cr_hz": fit.frequency, "f_cr_se_hz": fit.frequency_se, "f_cr_q": fit.q, "f_cr_q_se": fit.q_se,
                "f_cr_position_um": fit.position, "f_cr_drift_hz_per_um": fit.drift_hz_per_position,
                "f_cr_drift_se_hz_per_um": fit.drift_se, "f_cr_chi2_reduced": fit.chi2_reduced,
                "f_cr_band_hz": [fit.band_hz[0], fit.band_hz[1]],
                "f_cr_note": f"{fit.n_positions} tunes, one pole drifting smoothly (quadratic) along the sweep"})
    if fit.chi2_reduced > CHI2_REDUCED_MAX:
        out["f_cr_note"] += (f"; it does not describe the tunes (chi2_reduced = {fit.chi2_reduced:.3g} "
                             f"> {CHI2_REDUCED_MAX:g}): the f_CR error is scaled by its square root")
    return out
