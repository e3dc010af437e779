"""Per-position resonance (complex DHO fit) and antiresonance of a spectrogram.

Model of one tune, with t = (f − f_mid)/f_span::

    H(f) = A · f0² / (f0² − f² + i f f0 / Q) + B0 + B1 · t        (A, B0, B1 complex)

fitted by variable projection: for given (f0, Q) the complex coefficients follow from a linear
least-squares solve, so the nonlinear search is two-dimensional (a batched coarse grid, then a
Nelder–Mead refinement of the projected cost). Standard errors come from the full real Jacobian of all eight
parameters at the optimum, scaled by the residual variance. The resonant peak is R = −i Q A (the
resonant term at f0): ``amplitude`` = |R|, ``phase`` = arg R.

The antiresonance is the minimum of the fitted |H| strictly inside the window and next to the
resonance, accepted when it is at most ``depth_max`` of the background there and the data show
it too; otherwise it is reported absent with the reason (outside the window, too shallow, …).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .errors import AnalysisError

__all__ = ["DHOFit", "fit_branches", "fit_dho"]


@dataclass(frozen=True)
class DHOFit:
    """One complex DHO fit (units of the data for amplitudes; Hz; degrees)."""

    frequency: float
    frequency_se: float
    q: float
    q_se: float
    amplitude: float  # |R|, resonant peak amplitude
    amplitude_se: float
    phase_deg: float  # arg R
    phase_se_deg: float
    coef: np.ndarray  # complex (A, B0, B1)
    peak: complex  # R
    peak_cov: np.ndarray  # 2×2 covariance of (Re R, Im R)
    rms_residual: float
    fixed: bool  # f0, Q held fixed (only the linear coefficients fitted)
    f_mid: float
    f_span: float
    conjugate: bool  # the instrument's phase runs the other way (phase rises through resonance)

    def model(self, f) -> np.ndarray:
        """Fitted response at f (in the data's phase convention)."""
        f = np.asarray(f, float)
        m = _design(f, self.frequency, self.q, self.f_mid, self.f_span) @ self.coef
        return np.conj(m) if self.conjugate else m

    def background(self, f) -> np.ndarray:
        t = (np.asarray(f, float) - self.f_mid) / self.f_span
        b = self.coef[1] + self.coef[2] * t
        return np.conj(b) if self.conjugate else b

    @property
    def snr(self) -> float:
        return self.amplitude / self.amplitude_se if self.amplitude_se > 0 else float("inf")


def _lorentz(f, f0, q):
    return f0 * f0 / (f0 * f0 - f * f + 1j * f * f0 / q)


def _design(f, f0, q, f_mid, f_span):
    t = (f - f_mid) / f_span
    return np.stack([_lorentz(f, f0, q), np.ones_like(f, complex), t.astype(complex)], axis=-1)


def _project(M, h):
    coef, *_ = np.linalg.lstsq(M, h, rcond=None)
    return coef, h - M @ coef


def _grid_cost(f, h, f0s, qs, f_mid, f_span):
    """Variable-projection cost ‖h − M c‖² for every (f0, Q) pair at once (batched normal eqs)."""
    t = (f - f_mid) / f_span
    F0 = np.asarray(f0s, float)[:, None]
    Q = np.asarray(qs, float)[:, None]
    L = F0 * F0 / (F0 * F0 - f * f + 1j * f * F0 / Q)  # (G, N)
    n = f.size
    sL, sLt, sLL = L.sum(1), (L * t).sum(1), (np.abs(L) ** 2).sum(1)
    st, stt = t.sum(), (t * t).sum()
    G = np.empty((L.shape[0], 3, 3), complex)
    G[:, 0, 0] = sLL
    G[:, 0, 1] = np.conj(sL)
    G[:, 0, 2] = np.conj(sLt)
    G[:, 1, 0] = sL
    G[:, 1, 1] = n
    G[:, 1, 2] = st
    G[:, 2, 0] = sLt
    G[:, 2, 1] = st
    G[:, 2, 2] = stt
    b = np.stack([np.conj(L) @ h, np.full(L.shape[0], h.sum()), np.full(L.shape[0], t @ h)], axis=1)
    try:
        c = np.linalg.solve(G, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.full(L.shape[0], np.inf)
    return float(np.vdot(h, h).real) - np.einsum("gi,gi->g", np.conj(b), c).real


def _covariance(f, h, f0, q, coef, f_mid, f_span, fixed):
    M = _design(f, f0, q, f_mid, f_span)
    r = h - M @ coef
    A = coef[0]
    D = f0 * f0 - f * f + 1j * f * f0 / q
    cols = []
    if not fixed:
        dL_df0 = (2 * f0 * D - f0 * f0 * (2 * f0 + 1j * f / q)) / D**2
        dL_dq = 1j * f * f0**3 / (q * q * D**2)
        cols += [A * dL_df0, A * dL_dq]
    for k in range(M.shape[1]):
        cols += [M[:, k], 1j * M[:, k]]
    J = np.stack(cols, axis=1)
    Jr = np.concatenate([J.real, J.imag], axis=0)
    npar = Jr.shape[1]
    dof = max(2 * f.size - npar, 1)
    s2 = float(np.sum(np.abs(r) ** 2)) / dof
    norms = np.linalg.norm(Jr, axis=0)
    norms[norms == 0] = 1.0
    Jn = Jr / norms  # column scaling: f0 (Hz), Q and the coefficients differ by many decades
    try:
        cov = np.linalg.pinv(Jn.T @ Jn, rcond=1e-12) / np.outer(norms, norms) * s2
    except np.linalg.LinAlgError:  # pragma: no cover
        cov = np.full((npar, npar), np.inf)
    return cov, math.sqrt(s2 / 2)


def _result(f, h, f0, q, coef, f_mid, f_span, fixed, conj=False) -> DHOFit:
    cov, rms = _covariance(f, h, f0, q, coef, f_mid, f_span, fixed)
    A = coef[0]
    R = -1j * q * A
    off = 0 if fixed else 2
    # R = q·(Im A − i Re A) → Re R = q Im A, Im R = −q Re A
    # gradient wrt (q, ReA, ImA) when free, (ReA, ImA) when fixed
    g_re = np.zeros(cov.shape[0])
    g_im = np.zeros(cov.shape[0])
    if not fixed:
        g_re[1], g_im[1] = A.imag, -A.real
    g_re[off + 1] = q
    g_im[off + 0] = -q
    G = np.stack([g_re, g_im])
    pc = G @ cov @ G.T
    amp = abs(R)
    if amp > 0:
        u = np.array([R.real, R.imag]) / amp
        amp_se = float(math.sqrt(max(u @ pc @ u, 0.0)))
        v = np.array([-R.imag, R.real]) / amp**2
        ph_se = float(math.degrees(math.sqrt(max(v @ pc @ v, 0.0))))
    else:
        amp_se, ph_se = float(math.sqrt(np.trace(pc) / 2)), 180.0
    if fixed:
        f_se = q_se = float("nan")
    else:
        f_se = float(math.sqrt(max(cov[0, 0], 0.0)))
        q_se = float(math.sqrt(max(cov[1, 1], 0.0)))
    if conj:  # report R in the data's convention
        R = np.conj(R)
        pc = pc * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return DHOFit(float(f0), f_se, float(q), q_se, float(amp), amp_se,
                  float(math.degrees(math.atan2(R.imag, R.real))), ph_se, coef, complex(R), pc,
                  rms, fixed, f_mid, f_span, conj)


def _refine(f, h, f0, q, f_mid, f_span, lq_bounds, df, iters: int = 30):
    """Levenberg–Marquardt on (f0, ln Q) of the variable-projection residual (Kaufman Jacobian)."""
    lam = 1e-3

    def state(f0_, q_):
        M = _design(f, f0_, q_, f_mid, f_span)
        Q_, R_ = np.linalg.qr(M)
        c = np.linalg.solve(R_, Q_.conj().T @ h)
        r = h - M @ c
        return M, Q_, c, r, float(np.vdot(r, r).real)

    M, Qm, c, r, cost = state(f0, q)
    for _ in range(iters):
        D = f0 * f0 - f * f + 1j * f * f0 / q
        dL_df0 = (2 * f0 * D - f0 * f0 * (2 * f0 + 1j * f / q)) / D**2
        dL_dlnq = 1j * f * f0**3 / (q * D**2)
        cols = np.stack([dL_df0 * c[0] * df, dL_dlnq * c[0]], axis=1)
        cols = cols - Qm @ (Qm.conj().T @ cols)  # project out span(M)
        J = -np.concatenate([cols.real, cols.imag])
        rr = np.concatenate([r.real, r.imag])
        A = J.T @ J
        g = J.T @ rr
        improved = False
        for _ in range(8):
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-300), -g)
            f0n = f0 + step[0] * df
            lqn = min(max(math.log(q) + step[1], lq_bounds[0]), lq_bounds[1])
            qn = math.exp(lqn)
            Mn, Qn, cn, rn, costn = state(f0n, qn)
            if costn < cost:
                improved = True
                rel = (cost - costn) / max(cost, 1e-300)
                f0, q, M, Qm, c, r, cost = f0n, qn, Mn, Qn, cn, rn, costn
                lam = max(lam / 10, 1e-9)
                break
            lam *= 10
        if not improved or rel < 1e-12:
            break
    return f0, q


def fit_dho(
    frequency: np.ndarray,
    response: np.ndarray,
    *,
    f0: float | None = None,
    q: float | None = None,
    fixed: bool = False,
    conjugate: bool | None = None,
    q_range: tuple[float, float] = (5.0, 1e5),
) -> DHOFit:
    """Fit the complex DHO + linear complex background to one tune (``response`` complex).

    With ``fixed=True`` (needs ``f0`` and ``q``) only A, B0, B1 are fitted (used where the
    resonance has collapsed near the null and f0, Q are taken from the neighbouring positions).
    """
    f = np.asarray(frequency, float)
    h = np.asarray(response, complex)
    ok = np.isfinite(f) & np.isfinite(h)
    f, h = f[ok], h[ok]
    if f.size < 8:
        raise AnalysisError(f"a DHO fit needs at least 8 frequency points, have {f.size}")
    f_mid = 0.5 * (f[0] + f[-1])
    f_span = max(0.5 * (f[-1] - f[0]), 1.0)
    if fixed:
        if f0 is None or q is None:
            raise AnalysisError("fixed DHO fit needs f0 and q")
        cj = bool(conjugate)
        hh = np.conj(h) if cj else h
        coef, _ = _project(_design(f, f0, q, f_mid, f_span), hh)
        return _result(f, hh, f0, q, coef, f_mid, f_span, True, cj)
    df = float(np.median(np.diff(f)))
    if f0 is None:
        base = np.median(h.real) + 1j * np.median(h.imag)
        f0 = float(f[np.argmax(np.abs(h - base))])
    lq_lo, lq_hi = math.log(q_range[0]), math.log(q_range[1])
    # coarse grid over (f0 ± 2 bins, log Q) and both phase conventions
    best = (math.inf, f0, 300.0 if q is None else q, False)
    qs = np.exp(np.linspace(math.log(20), math.log(5000), 7)) if q is None else [q]
    convs = [False, True] if conjugate is None else [bool(conjugate)]
    F0g, Qg = np.meshgrid(f0 + df * np.linspace(-1, 1, 5), np.asarray(qs, float), indexing="ij")
    for cj in convs:
        hh = np.conj(h) if cj else h
        cost = _grid_cost(f, hh, F0g.ravel(), Qg.ravel(), f_mid, f_span)
        i = int(np.argmin(cost))
        if cost[i] < best[0]:
            best = (float(cost[i]), float(F0g.ravel()[i]), float(Qg.ravel()[i]), cj)
    _, fc, qq, cj = best
    h = np.conj(h) if cj else h
    f0_fit, q_fit = _refine(f, h, fc, qq, f_mid, f_span, (lq_lo, lq_hi), df)
    if not (f[0] <= f0_fit <= f[-1]):
        f0_fit, q_fit = fc, qq
    coef, _ = _project(_design(f, f0_fit, q_fit, f_mid, f_span), h)
    return _result(f, h, f0_fit, q_fit, coef, f_mid, f_span, False, cj)


def _antiresonance(fit: DHOFit, f: np.ndarray, amp: np.ndarray, depth_max: float, edge_bins: int):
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
    fits: list[DHOFit] = []
    # one phase convention for the sweep, decided on the position with the tallest peak
    ratio = np.max(amp, axis=1) / np.maximum(np.median(amp, axis=1), 1e-300)
    conj = fit_dho(f, H[int(np.argmax(ratio))]).conjugate
    for k in range(n):
        fits.append(fit_dho(f, H[k], conjugate=conj))
    valid = np.array([ft.snr >= snr_min and f[0] <= ft.frequency <= f[-1] and ft.q > 1
                      for ft in fits])
    fixed = np.zeros(n, bool)
    if valid.sum() >= 1 and (~valid).any():
        fv = np.array([ft.frequency for ft in fits])[valid]
        qv = np.array([ft.q for ft in fits])[valid]
        for k in np.flatnonzero(~valid):
            f0 = float(np.interp(pos[k], pos[valid], fv))
            q0 = float(np.exp(np.interp(pos[k], pos[valid], np.log(qv))))
            fits[k] = fit_dho(f, H[k], f0=f0, q=q0, fixed=True, conjugate=conj)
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
