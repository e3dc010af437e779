"""The damped harmonic oscillator (DHO) near a contact resonance, and its fits.

Near the first contact resonance the beam model's response (paper Eqs. S1–S18, :mod:`nullspot.solver`)
at any detection position is, to a good approximation, that of one damped harmonic oscillator
plus a slowly varying background from the other modes and the non-resonant drive. The paper
reads its spectrograms this way: the *resonance branch* is the oscillator's frequency f0 per
detection position, the *antiresonance branch* the zero of oscillator + background, and the
resonant null spot the position where the oscillator's amplitude vanishes (main text, Figs. 2a,
3b, S6). The paper writes no DHO equation; the model here is the standard one of
contact-resonance AFM and dual AC resonance tracking (DART; Gannepalli et al., Nanotechnology 22,
355705 (2011)), with the e^{iωt} convention of the solver::

    H(f) = A · f0² / (f0² − f² + i f f0 / Q)                        (damped_oscillator_transfer · A)

* :func:`damped_oscillator_transfer` — f0² / (f0² − f² + i f f0/Q), the oscillator per unit
  quasistatic amplitude.
* :func:`damped_oscillator_from_two_frequencies` — f0, Q and the drive from the complex response
  at two frequencies, solved exactly (what DART tracks).
* :func:`fit_damped_oscillator` — a least-squares fit of oscillator + linear complex background
  to a whole tune, with standard errors (used per position of a measured spectrogram).
* :func:`fit_shared_oscillator` — one oscillator (f0, Q, a smooth drift of f0 along the sweep)
  fitted jointly to every tune of a sweep, each with its own amplitude and quadratic background,
  on a band round the resonance, noise-weighted: the sweep's contact resonance f_CR = |f*|.

Only numpy here: this module is part of the core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

__all__ = ["SHARED_BACKGROUND_ORDER", "SHARED_BAND_LINE_WIDTHS", "SHARED_BAND_MIN_STEPS", "DampedOscillatorFit",
           "SharedOscillatorFit", "damped_oscillator_from_two_frequencies", "damped_oscillator_transfer",
           "fit_damped_oscillator", "fit_shared_oscillator", "shared_fit_band"]


def damped_oscillator_transfer(frequency, resonance_frequency: float, quality_factor: float):
    """f0² / (f0² − f² + i f f0/Q): the DHO response per unit quasistatic amplitude (complex)."""
    f = np.asarray(frequency, float)
    f0, q = resonance_frequency, quality_factor
    return f0 * f0 / (f0 * f0 - f * f + 1j * f * f0 / q)


def damped_oscillator_from_two_frequencies(f1: float, a1: float, phase1_deg: float, f2: float,
                                           a2: float, phase2_deg: float) -> dict:
    """DHO f0, Q, drive amplitude and phase from the response at two frequencies (DART).

    Model: H(f) = A_d e^{iφ_d} f0² / (f0² − f² + i f0 f/Q). The ratio H1/H2 depends only on
    (f0², f0/Q), which enter linearly: one complex equation, two real unknowns, solved exactly.
    Returns ``{"f0_hz", "q_factor", "drive_amplitude", "drive_phase_deg"}``; responses that no
    DHO produces → :class:`ParameterError`.
    """
    if not (f1 > 0 and f2 > 0 and f1 != f2 and a1 > 0 and a2 > 0):
        raise ParameterError("DHO fit needs two distinct positive frequencies and positive amplitudes")
    h1 = a1 * np.exp(1j * math.radians(phase1_deg))
    h2 = a2 * np.exp(1j * math.radians(phase2_deg))
    r = h1 / h2
    # (r − 1) u + i v (r f1 − f2) = r f1² − f2²  with u = f0², v = f0/Q
    b = r * f1 - f2  # i v b = v (−Im b + i Re b)
    m = np.array([[(r - 1).real, -b.imag], [(r - 1).imag, b.real]])
    rhs = np.array([(r * f1**2 - f2**2).real, (r * f1**2 - f2**2).imag])
    u, v = np.linalg.solve(m, rhs)
    if u <= 0 or v <= 0:
        raise ParameterError("the two responses are not consistent with a damped harmonic oscillator")
    f0 = math.sqrt(u)
    q = f0 / v
    drive = h1 / damped_oscillator_transfer(f1, f0, q)
    return {"f0_hz": f0, "q_factor": q, "drive_amplitude": abs(drive),
            "drive_phase_deg": math.degrees(np.angle(drive))}


# --------------------------------------------------------------------------------------------
# least-squares fit of a whole tune


@dataclass(frozen=True)
class DampedOscillatorFit:
    """One complex DHO fit of a tune (units of the data for amplitudes; Hz; degrees).

    Model, with t = (f − f_mid)/f_span: H(f) = A · f0²/(f0² − f² + i f f0/Q) + B0 + B1·t, with
    A, B0, B1 complex (``coef``). The resonant peak R = −i Q A is the oscillator term at f0:
    ``amplitude`` = |R|, ``phase_deg`` = arg R.
    """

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
        """The fitted background B0 + B1·t at f (in the data's phase convention)."""
        t = (np.asarray(f, float) - self.f_mid) / self.f_span
        b = self.coef[1] + self.coef[2] * t
        return np.conj(b) if self.conjugate else b

    @property
    def snr(self) -> float:
        """Resonant amplitude over its standard error."""
        return self.amplitude / self.amplitude_se if self.amplitude_se > 0 else float("inf")


def _design(f, f0, q, f_mid, f_span):
    t = (f - f_mid) / f_span
    return np.stack([damped_oscillator_transfer(f, f0, q), np.ones_like(f, complex), t.astype(complex)], axis=-1)


def _transfer_derivatives(f, f0, q):
    """∂/∂f0 and ∂/∂Q of :func:`damped_oscillator_transfer`."""
    D = f0 * f0 - f * f + 1j * f * f0 / q
    return (2 * f0 * D - f0 * f0 * (2 * f0 + 1j * f / q)) / D**2, 1j * f * f0**3 / (q * q * D**2)


def _project(M, h):
    coef, *_ = np.linalg.lstsq(M, h, rcond=None)
    return coef, h - M @ coef


def _grid_cost(f, h, f0s, qs, f_mid, f_span):
    """Variable-projection cost ‖h − M c‖² for every (f0, Q) pair at once (batched normal eqs)."""
    t = (f - f_mid) / f_span
    L = damped_oscillator_transfer(f, np.asarray(f0s, float)[:, None], np.asarray(qs, float)[:, None])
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
    cols = []
    if not fixed:
        dL_df0, dL_dq = _transfer_derivatives(f, f0, q)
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


def _result(f, h, f0, q, coef, f_mid, f_span, fixed, conj=False) -> DampedOscillatorFit:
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
    return DampedOscillatorFit(float(f0), f_se, float(q), q_se, float(amp), amp_se,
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
        return Q_, c, r, float(np.vdot(r, r).real)

    Qm, c, r, cost = state(f0, q)
    for _ in range(iters):
        dL_df0, dL_dq = _transfer_derivatives(f, f0, q)
        cols = np.stack([dL_df0 * c[0] * df, q * dL_dq * c[0]], axis=1)  # d/d(ln Q) = Q d/dQ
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
            Qn, cn, rn, costn = state(f0n, qn)
            if costn < cost:
                improved = True
                rel = (cost - costn) / max(cost, 1e-300)
                f0, q, Qm, c, r, cost = f0n, qn, Qn, cn, rn, costn
                lam = max(lam / 10, 1e-9)
                break
            lam *= 10
        if not improved or rel < 1e-12:
            break
    return f0, q


def fit_damped_oscillator(
    frequency: np.ndarray,
    response: np.ndarray,
    *,
    f0: float | None = None,
    q: float | None = None,
    fixed: bool = False,
    conjugate: bool | None = None,
    q_range: tuple[float, float] = (5.0, 1e5),
) -> DampedOscillatorFit:
    """Fit the complex DHO + linear complex background to one tune (``response`` complex).

    Variable projection: for given (f0, Q) the complex coefficients A, B0, B1 follow from a linear
    least-squares solve, so the nonlinear search is two-dimensional — a batched coarse grid
    (f0 ± 1 bin around the largest deviation from the median, 7 values of Q, both phase
    conventions unless ``conjugate`` is given), then Levenberg–Marquardt on (f0, ln Q) within
    ``q_range``. Standard errors come from the full real Jacobian of all eight parameters at the
    optimum, scaled by the residual variance. With ``fixed=True`` (needs ``f0`` and ``q``) only
    A, B0, B1 are fitted (used where the resonance has collapsed near the null and f0, Q are
    taken from the neighbouring positions). Fewer than 8 finite points → :class:`ParameterError`.
    """
    f = np.asarray(frequency, float)
    h = np.asarray(response, complex)
    ok = np.isfinite(f) & np.isfinite(h)
    f, h = f[ok], h[ok]
    if f.size < 8:
        raise ParameterError(f"a DHO fit needs at least 8 finite frequency points, have {f.size}")
    f_mid = 0.5 * (f[0] + f[-1])
    f_span = max(0.5 * (f[-1] - f[0]), 1.0)
    if fixed:
        if f0 is None or q is None:
            raise ParameterError("a fixed DHO fit needs f0 and q")
        cj = bool(conjugate)
        hh = np.conj(h) if cj else h
        coef, _ = _project(_design(f, f0, q, f_mid, f_span), hh)
        return _result(f, hh, f0, q, coef, f_mid, f_span, True, cj)
    df = float(np.median(np.diff(f)))
    if f0 is None:
        base = np.median(h.real) + 1j * np.median(h.imag)
        f0 = float(f[np.argmax(np.abs(h - base))])
    lq_lo, lq_hi = math.log(q_range[0]), math.log(q_range[1])
    # coarse grid over (f0 ± 1 bin, log Q) and both phase conventions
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


# --------------------------------------------------------------------------------------------
# one resonance shared by every position of a sweep

#: Half-width of the band fitted around the resonance, in line widths f0/Q, with a quadratic
#: complex background (:data:`SHARED_BACKGROUND_ORDER`). Over a whole tune window (±60 kHz, 15–40
#: line widths) the background of the other modes and drives is curved; a linear background then
#: leaves an error near the peak that moves each tune's f0 by ~ (error / |R|) × line width, R the
#: resonant peak — up to 5 Hz next to the null on the virtual instrument's noiseless sweeps, 0.3–2.8
#: standard errors at every position with one sign on each side of the null, so no average over
#: positions removes it. The leftover of a quadratic background over ±10 line widths is of order
#: (10 f0/Q / D)³ with D ≳ f0 the distance to the mirror pole and the other modes. Measured on the
#: same noiseless sweeps (joint fit started at the truth): bias/standard error 0.27 (linear, ±6),
#: 0.11 (linear, ±4), ≤ 0.01 (quadratic, ±10) at 250 nN (Q ≈ 93, the widest line); the error of
#: the quadratic ±10 band is within 4 % of the ±15 band's and 3–8 % below the linear ±6 band's.
SHARED_BAND_LINE_WIDTHS = 10.0
#: Polynomial order of each tune's complex background in the shared fit (see above).
SHARED_BACKGROUND_ORDER = 2
#: The band keeps at least this many frequency steps on each side of the resonance: a line
#: narrower than a few steps (an under-sampled tune) is fitted on its neighbourhood, not on 5 points.
SHARED_BAND_MIN_STEPS = 20


def shared_fit_band(frequency, f0_low: float, f0_high: float, q: float) -> tuple[float, float]:
    """The band (Hz) of :func:`fit_shared_oscillator`: ±:data:`SHARED_BAND_LINE_WIDTHS` line widths
    f0/Q (at least :data:`SHARED_BAND_MIN_STEPS` frequency steps) beyond the lowest and highest f0
    of the tunes, clipped to the window."""
    f = np.asarray(frequency, float)
    df = float(np.median(np.diff(f))) if f.size > 1 else 0.0
    half = max(SHARED_BAND_LINE_WIDTHS * 0.5 * (f0_low + f0_high) / q, SHARED_BAND_MIN_STEPS * df)
    return max(f0_low - half, float(f[0])), min(f0_high + half, float(f[-1]))


@dataclass(frozen=True)
class SharedOscillatorFit:
    """One resonance fitted jointly to every tune of a sweep (:func:`fit_shared_oscillator`).

    ``frequency`` is the pole modulus f0 = |f*| of the damped mode (the DHO's f0, the paper's contact
    resonance f_CR read as the complex eigenfrequency's modulus, *not* the amplitude-peak frequency,
    which lies ≈ f0/(4Q²) lower and moves with the detection position and the background), at
    ``position`` (where along the sweep it is best known, see :func:`fit_shared_oscillator`);
    ``drift_hz_per_position`` its local slope along the sweep there (0 with no positions given).
    Standard errors are scaled by χ²ᵣ (the data's own scatter about the model: a fit that leaves
    more scatter than ``sigma`` says reports wider errors, and says so through ``chi2_reduced``).
    """

    frequency: float
    frequency_se: float
    q: float
    q_se: float
    drift_hz_per_position: float
    drift_se: float
    position: float
    chi2_reduced: float
    dof: int
    n_positions: int
    band_hz: tuple[float, float]
    coef: np.ndarray  # (kept tune, 1 + background order + 1) complex: A, B0, B1, …
    conjugate: bool
    kept: np.ndarray  # bool per input tune: fitted (≥ 8 usable points in the band)
    tune_f0: np.ndarray  # f0 at each kept tune, f0 + g·(x_k − position)
    f_mid: float
    f_span: float

    def model(self, f) -> np.ndarray:
        """Fitted response of every kept tune at f (kept tune × f, in the data's phase convention)."""
        f = np.asarray(f, float)
        t = (f - self.f_mid) / self.f_span
        L = damped_oscillator_transfer(f[None, :], self.tune_f0[:, None], self.q)
        m = self.coef[:, :1] * L + sum(self.coef[:, 1 + j:2 + j] * t[None, :] ** j
                                       for j in range(self.coef.shape[1] - 1))
        return np.conj(m) if self.conjugate else m


def _shared_state(f, hw, wt, f0k, q, t, order):
    """Per position: weighted design, QR, coefficients, weighted residual (NaN points dropped)."""
    out = []
    for k in range(hw.shape[0]):
        m = wt[k] > 0
        L = damped_oscillator_transfer(f[m], f0k[k], q)
        M = np.stack([L] + [t[m] ** j + 0j for j in range(order + 1)], axis=1) * wt[k, m][:, None]
        Qm, Rm = np.linalg.qr(M)
        c = np.linalg.solve(Rm, Qm.conj().T @ hw[k, m])
        out.append((m, Qm, c, hw[k, m] - M @ c))
    return out


def fit_shared_oscillator(
    frequency: np.ndarray,
    responses: np.ndarray,
    *,
    f0: float,
    q: float,
    positions: np.ndarray | None = None,
    sigma: np.ndarray | None = None,
    conjugate: bool = False,
    band_hz: tuple[float, float] | None = None,
    background_order: int = SHARED_BACKGROUND_ORDER,
    drift_order: int = 2,
    q_range: tuple[float, float] = (5.0, 1e5),
    iters: int = 40,
) -> SharedOscillatorFit:
    """One damped oscillator shared by every tune of a sweep, each tune with its own complex
    amplitude and smooth complex background (``responses``: position × frequency, complex).

    The pole (f0, Q) belongs to the beam and the contact, not to the laser position: every tune
    of a sweep rings at the same complex eigenfrequency, with a position-dependent residue. Model
    of tune k, with t = (f − f_mid)/f_span::

        H_k(f) = A_k · f0_k² / (f0_k² − f² + i f f0_k/Q) + Σ_j B_kj t^j,   f0_k = f0 + Σ_j g_j u_k^j

    fitted on ``band_hz``, by default :func:`shared_fit_band` round the start f0 (a drifting sweep:
    give the band round the lowest and highest per-position f0).
    With ``positions`` x_k, a drift of f0 along the sweep, a polynomial of degree ``drift_order``
    (at most the number of distinct positions − 1) in the scaled position u_k, is fitted too: real
    contacts stiffen along a sweep (the real sample: 357.1, 358.3, 359.0 kHz at 0, 10, 25 µm; a
    stiffness growing linearly with travel makes f0 concave in it, and a linear drift then leaves
    a bias of f0 of ~20 standard errors on the realistic virtual sweep). The reported f0 is the
    drifting f0 where along the sweep it is best known (smallest variance; for a linear drift,
    where f0 and the drift are uncorrelated and its error is that of a shared f0 with no drift),
    with the local slope there as the drift. Without positions the pole is the same for all tunes. ``sigma`` (per real component: a number, one per tune, or
    one per point) weights each point, e.g. the tune noise √(σ0² + ε²|H|²) of
    :class:`nullspot.experiment.noise.TuneNoise`; None: equal weights. ``f0``, ``q``: start values
    (e.g. the median of per-position fits). ``conjugate``: the data's phase rises through the
    resonance (fit the conjugate).

    Variable projection: for given (f0, ln Q, g_j) every tune's linear coefficients follow from its
    own least-squares solve, so the nonlinear search is over 2–4 parameters; Levenberg–Marquardt
    with the projected (Kaufman) Jacobian. The covariance of (f0, ln Q, g_j) is the Gauss–Newton
    (JᵀJ)⁻¹ of the projected Jacobian — the nonlinear parameters' block with every linear
    coefficient marginalised — times χ²ᵣ. Fewer than 8 usable points in the band of any tune
    drop that tune; no tune left → :class:`ParameterError`.
    """
    f = np.asarray(frequency, float)
    h = np.atleast_2d(np.asarray(responses, complex))
    if h.shape[1] != f.size:
        raise ParameterError(f"responses have {h.shape[1]} frequencies, the frequency axis {f.size}")
    if not (f0 > 0 and q > 0 and math.isfinite(f0) and math.isfinite(q)):
        raise ParameterError(f"a shared oscillator fit needs positive start values, got f0={f0!r}, q={q!r}")
    if conjugate:
        h = np.conj(h)
    s = np.ones(h.shape) if sigma is None else np.asarray(sigma, float)
    if s.ndim == 1 and s.size == h.shape[0] != f.size:
        s = s[:, None]  # one σ per tune
    try:
        s = np.broadcast_to(s, h.shape)
    except ValueError:
        raise ParameterError(f"sigma of shape {np.shape(sigma)} does not match the responses {h.shape}") from None
    band = shared_fit_band(f, f0, f0, q) if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
    sel = (f >= band[0]) & (f <= band[1])
    f = f[sel]
    h, s = h[:, sel], s[:, sel]
    good = np.isfinite(h) & np.isfinite(s) & (s > 0)
    keep = good.sum(axis=1) >= 8
    if not keep.any():
        raise ParameterError(f"no tune has 8 usable points within {band[0]:.6g}–{band[1]:.6g} Hz")
    h, s, good = h[keep], s[keep], good[keep]
    wt = np.where(good, 1.0 / np.where(good, s, 1.0), 0.0)
    hw = np.where(good, h, 0.0) * wt
    f_mid = 0.5 * (f[0] + f[-1])
    f_span = max(0.5 * (f[-1] - f[0]), 1.0)
    t = (f - f_mid) / f_span
    x = np.zeros(h.shape[0]) if positions is None else np.asarray(positions, float)[keep]
    nd = min(int(drift_order), np.unique(x).size - 1) if positions is not None else 0  # drift terms
    w_pos = np.sum(np.abs(hw) ** 2, axis=1)  # reference position: signal-weighted centre
    x_c = float(np.sum(w_pos * x) / np.sum(w_pos)) if nd else 0.0
    x_s = max(0.5 * float(np.ptp(x)), 1e-300) if nd else 1.0
    u = (x - x_c) / x_s  # scaled position: drift coefficients g_j in Hz per x_s^j
    U = np.stack([u**j for j in range(1, nd + 1)], axis=1) if nd else np.zeros((u.size, 0))
    lq_lo, lq_hi = math.log(q_range[0]), math.log(q_range[1])
    df = max(f0 / q, 1.0)  # scale of f0 and drift steps: one line width
    order = int(background_order)

    def tune_f0(p):
        return p[0] + U @ p[2:]

    def evaluate(p):
        st = _shared_state(f, hw, wt, tune_f0(p), math.exp(p[1]), t, order)
        return st, float(sum(np.vdot(r, r).real for *_, r in st))

    def jacobian(p, st):
        q_, fk = math.exp(p[1]), tune_f0(p)
        blocks = []
        for k, (m, Qm, c, _) in enumerate(st):
            dL_df0, dL_dq = _transfer_derivatives(f[m], fk[k], q_)
            d0 = dL_df0 * c[0] * df
            cols = np.stack([d0, q_ * dL_dq * c[0]] + [d0 * U[k, j] for j in range(nd)], axis=1)
            cols = cols * wt[k, m][:, None]
            cols = cols - Qm @ (Qm.conj().T @ cols)
            blocks.append(-np.concatenate([cols.real, cols.imag]))
        return blocks

    p = np.concatenate([[float(f0), math.log(q)], np.zeros(nd)])
    st, cost = evaluate(p)
    lam = 1e-3
    for _ in range(iters):
        blocks = jacobian(p, st)
        A = sum(b.T @ b for b in blocks)
        gvec = sum(b.T @ np.concatenate([r.real, r.imag]) for b, (*_, r) in zip(blocks, st))
        improved, rel = False, 0.0
        for _ in range(10):
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-300), -gvec)
            pn = p + step * np.concatenate([[df, 1.0], np.full(nd, df)])
            pn[1] = min(max(pn[1], lq_lo), lq_hi)
            stn, costn = evaluate(pn)
            if costn < cost:
                rel = (cost - costn) / max(cost, 1e-300)
                p, st, cost, improved = pn, stn, costn, True
                lam = max(lam / 10, 1e-9)
                break
            lam *= 10
        if not improved or rel < 1e-13:
            break
    blocks = jacobian(p, st)
    A = sum(b.T @ b for b in blocks)
    n_lin = 2 * (order + 2) * h.shape[0]
    dof = max(int(2 * good.sum()) - n_lin - 2 - nd, 1)
    chi2r = cost / dof  # per real component: weighted residual |r|² counts re and im
    try:
        cov = np.linalg.inv(A) * chi2r
    except np.linalg.LinAlgError:
        cov = np.full(A.shape, np.inf)
    scale = np.concatenate([[df, 1.0], np.full(nd, df)])
    cov = cov * np.outer(scale, scale)  # (f0 Hz, ln Q, g_j Hz)
    q_fit = float(math.exp(p[1]))
    # report f0 where along the sweep it is best known: the minimum over the span of the variance
    # of f0 + Σ g_j u^j (for a linear drift: where f0 and g are uncorrelated, and the error equals
    # a shared f0's with no drift)
    ug = np.linspace(u.min(), u.max(), 401) if nd else np.zeros(1)
    V = np.stack([np.ones_like(ug), np.zeros_like(ug)] + [ug**j for j in range(1, nd + 1)], axis=1)
    var = np.einsum("gi,ij,gj->g", V, cov, V)
    i = int(np.argmin(var))
    f_at, var_at, pos_at = float(V[i] @ p), float(var[i]), x_c + x_s * float(ug[i])
    if nd:  # local slope df0/dx at that position and its error
        S = np.concatenate([[0.0, 0.0], [j * ug[i] ** (j - 1) for j in range(1, nd + 1)]]) / x_s
        g, g_se = float(S @ p), float(math.sqrt(max(S @ cov @ S, 0.0)))
    else:
        g, g_se = 0.0, 0.0
    coef = np.array([c for (_, _, c, _) in st])
    return SharedOscillatorFit(f_at, float(math.sqrt(max(var_at, 0.0))), q_fit,
                               q_fit * float(math.sqrt(max(cov[1, 1], 0.0))), g, g_se, float(pos_at),
                               float(chi2r), dof, int(h.shape[0]), (float(f[0]), float(f[-1])), coef,
                               bool(conjugate), keep, tune_f0(p), f_mid, f_span)
