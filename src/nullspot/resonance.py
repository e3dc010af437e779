"""Contact resonance: undamped eigenfrequencies, complex eigenvalue (Q) and the damped peak.

The first contact mode is bracketed from below by scanning the sign of the undamped system
determinant (it is real and changes sign at each eigenfrequency); the root in the bracket is that
of the Chebyshev interpolant of the analytic determinant (an entire function of ω) on 16 nodes
of the bracket (a bracketed Illinois iteration where the interpolant does not resolve it). The
damped complex eigenfrequency ω* follows from parabola steps on the analytic determinant started
there, Q = |ω*|/(2 Im ω*). The contact-resonance frequency f_CR is the peak of the piezo-driven
displacement at mid-lever searched only within a few line widths of Re ω* — never a global
maximum over a wide band, where a higher mode can be taller — on the interpolant of z·(f − f*)
(the mode's pole removed, so analytic across the window) from one evaluation.

All routines are vectorised over a batch of contact stiffnesses (a :class:`BeamModel` whose
stiffness arrays are 1-D); each step is one evaluation for the whole batch, so a single contact
costs a handful of solver calls (issue #13).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .drive import unit_amplitudes
from .errors import NullspotError, ParameterError
from .probe import BETA1_L
from .solver import BeamModel

class ResonanceNotFoundError(NullspotError, RuntimeError):
    """The contact resonance could not be bracketed (e.g. no drive couples to the lever)."""


#: Clamped–clamped eigenvalues βL of the first modes: the stiffest constraint a contact can add.
_BETA_CC = (4.730040744862704, 7.853204624095838, 10.995607838001671, 14.137165491257464)

#: Unit piezo drive (d1 = 1 m) in channel order.
PIEZO_UNIT = unit_amplitudes("d1")


#: What an overdamped contact mode reports instead of f_CR: a damped oscillator's amplitude has a
#: maximum only for Q > 1/√2.
NO_PEAK_NOTE = "no resonance peak (Q < 1/√2)"
MIN_PEAK_Q = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Resonance:
    """First contact resonance of one contact (SI).

    ``frequency`` is NaN and ``note`` is :data:`NO_PEAK_NOTE` when the mode is overdamped
    (Q < 1/√2): the response then has no peak, and a search window's edge is no f_CR.
    """

    frequency: float  # f_CR, peak of |z(L/2)| under piezo drive, Hz (NaN without a peak)
    undamped_frequency: float  # undamped eigenfrequency, Hz
    q_factor: float  # |ω*|/(2 Im ω*) of the damped eigenvalue (inf when undamped)
    complex_frequency: complex  # ω*/2π, Hz
    note: str = ""  # NO_PEAK_NOTE for an overdamped mode

    @property
    def natural_frequency(self) -> float:
        """|ω*|/2π (Hz): f_CR where there is a peak, else the damped mode's natural frequency."""
        return self.frequency if math.isfinite(self.frequency) else abs(self.complex_frequency)


def _illinois(fun, a, b, fa, fb, rtol=1e-13, maxiter=100):
    """Vectorised bracketed root finding (Illinois variant of regula falsi)."""
    a, b, fa, fb = (np.array(v, float) for v in (a, b, fa, fb))
    side = np.zeros(a.shape, int)
    for _ in range(maxiter):
        done = np.abs(b - a) <= rtol * np.abs(b)
        if np.all(done):
            break
        c = (a * fb - b * fa) / (fb - fa)
        bad = ~np.isfinite(c) | (c <= np.minimum(a, b)) | (c >= np.maximum(a, b))
        c = np.where(bad, 0.5 * (a + b), c)
        fc = fun(c)
        left = np.sign(fc) == np.sign(fa)
        # replace a (same sign) or b; halve the stale end's value on repeated sides (Illinois)
        new_a = np.where(left, c, a)
        new_fa = np.where(left, fc, np.where(side == -1, fa / 2, fa))
        new_b = np.where(left, b, c)
        new_fb = np.where(left, np.where(side == 1, fb / 2, fb), fc)
        side = np.where(left, 1, -1)
        keep = done | (fc == 0)
        a = np.where(done, a, np.where(fc == 0, c, new_a))
        b = np.where(done, b, np.where(fc == 0, c, new_b))
        fa = np.where(keep, fa, new_fa)
        fb = np.where(keep, fb, new_fb)
    return 0.5 * (a + b)


def tip_mass_lower_bound(probe) -> float:
    """Dunkerley's lower bound (Hz) on the first free mode of the lever with its tip mass.

    1/ω₁² ≤ 1/ω_free² + m_T x_c³/(3EI) + J x_c/EI with J = m_T (H/4)² (the tip's rotary inertia,
    Eq. S8): the flexibilities of a clamped beam at x_c times the tip's mass and inertia. Springs
    and dashpots of a contact only raise the undamped modes, so no contact mode lies below it.
    Equals the free resonance without a tip mass.
    """
    w_free = 2 * math.pi * probe.free_resonance_hz
    xc, ei, mt = probe.contact_position, probe.flexural_rigidity, probe.tip_mass
    inv_w2 = 1.0 / w_free**2 + mt * xc**3 / (3 * ei) + mt * (probe.tip_height / 4) ** 2 * xc / ei
    return 1.0 / (2 * math.pi * math.sqrt(inv_w2))


@functools.lru_cache(maxsize=64)
def _scan_grid(f_lo: float, f_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Geometric scan grid from f_lo to f_hi in ≤ 5 % steps (Hz) and its angular frequencies (1, n)
    (read-only, memoised: it depends on the probe only)."""
    grid = np.geomspace(f_lo, f_hi, int(math.log(f_hi / f_lo) / math.log(1.05)) + 2)
    omega = 2 * np.pi * grid[None]
    for a in (grid, omega):
        a.setflags(write=False)
    return grid, omega


def _brackets(bm: BeamModel, n_modes: int):
    """The scan of :func:`eigenfrequencies`: (f_lo, [(mode, rows, lo, hi, det(lo), det(hi)), …]) with
    the brackets (Hz) of the first ``n_modes`` sign changes of the undamped determinant, per mode
    the batch rows that have one."""
    if not 1 <= n_modes <= len(_BETA_CC):
        raise ParameterError(f"n_modes must be in 1..{len(_BETA_CC)}, got {n_modes!r}")
    nb = bm.batch_size
    f_free = bm.probe.free_resonance_hz
    span = bm.layout.contact
    f_hi = 1.3 * f_free * (_BETA_CC[n_modes - 1] / (BETA1_L * span)) ** 2
    f_hi = min(f_hi, 0.999 * bm.max_frequency(damped=False))
    f_lo = 0.05 * tip_mass_lower_bound(bm.probe)
    # 5 % steps: contact modes of a cantilever are never that close (f2/f1 > 2.5)
    grid, omega = _scan_grid(f_lo, f_hi)
    # the analytic determinant: its sign is that of the scaled one (a positive factor apart)
    det = bm.determinant(omega if nb == 1 else np.broadcast_to(omega, (nb, grid.size)), analytic=True,
                         damped=False).real
    sgn = np.sign(det)
    change = sgn[:, 1:] * sgn[:, :-1] < 0
    brackets = []
    count = change.sum(axis=1)
    for m in range(n_modes):
        has = count > m
        if not has.any():
            continue
        idx = np.argmax(change if m == 0 else np.cumsum(change, axis=1) > m, axis=1)
        rows = np.nonzero(has)[0]
        i = idx[rows]
        brackets.append((m, rows, grid[i], grid[i + 1], det[rows, i], det[rows, i + 1]))
    return f_lo, brackets


def eigenfrequencies(bm: BeamModel, n_modes: int = 1) -> np.ndarray:
    """Undamped eigenfrequencies (Hz) of the first ``n_modes`` modes, shape (batch, n_modes).

    The scan starts well below the lowest mode the lever can have (20× below
    :func:`tip_mass_lower_bound`, which a contact only raises) and stops above the n-th
    clamped–clamped mode of the solved span, the stiffest boundary condition a contact can impose.
    """
    nb = bm.batch_size
    f_lo, brackets = _brackets(bm, n_modes)
    out = np.full((nb, n_modes), np.nan)
    if not brackets:
        return out
    # every bracket of every mode in one evaluation: the analytic determinant (entire in ω, real
    # for the undamped system) on Chebyshev nodes of the bracket, and the root of its interpolant
    lo = np.full((nb, n_modes), f_lo)
    hi = np.full((nb, n_modes), f_lo * (1 + 1e-3))
    for m, rows, a, b, _, _ in brackets:
        lo[rows, m], hi[rows, m] = a, b
    half = (hi - lo) / 2
    nodes = lo[..., None] + half[..., None] * (1 + _CHEB_NODES)  # (nb, n_modes, K)
    vals = bm.determinant(2 * np.pi * nodes.reshape(nb, -1), analytic=True, damped=False).real.reshape(nodes.shape)
    root, ok = _chebyshev_root(vals)
    f_root = lo + half * (1 + root)
    for m, rows, a, b, da, db in brackets:
        out[rows, m] = f_root[rows, m]
        bad = ~ok[rows, m]
        if bad.any():  # the interpolant does not resolve the determinant: bracketed iteration
            sub = bm.undamped().subset(rows[bad])

            def fun(f, sub=sub):
                return sub.determinant(2 * np.pi * f, analytic=True).real

            out[rows[bad], m] = _illinois(fun, a[bad], b[bad], da[bad], db[bad])
    return out


#: Which of the six points of a joint parabola step (:func:`_mode_roots`) are damped.
_JOINT_DAMPED = np.array([False, False, False, True, True, True])


def _mode_roots(bm: BeamModel, mode: int, maxiter: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Undamped eigenfrequency (Hz, (batch,)) and damped eigenfrequency ω*/2π (complex Hz) of contact
    ``mode`` (1-based) for every batch entry; NaN where the scan finds no bracket.

    Both roots by the parabola steps of :func:`complex_eigenfrequency`, started at the chord root of
    the scan's bracket, the undamped and the damped determinant at their three points each in one
    evaluation per step. The undamped iterate is real (the real part of its step) and must stay in the
    bracket; a row where it leaves takes :func:`eigenfrequencies` (Chebyshev interpolant) instead.
    """
    nb = bm.batch_size
    _, brackets = _brackets(bm, mode)
    lo, hi, chord = (np.full(nb, np.nan) for _ in range(3))
    for m, rows, a, b, da, db in brackets:
        if m == mode - 1:
            lo[rows], hi[rows] = 2 * np.pi * a, 2 * np.pi * b
            chord[rows] = 2 * np.pi * (a - da * (b - a) / (db - da))
    w = np.stack([chord, chord], axis=1) + 0j  # (undamped, damped) iterates, rad/s
    active = np.isfinite(w)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(maxiter):
            h = 1e-4 * np.abs(w)
            d = bm.determinant((w[..., None] + h[..., None] * _PARABOLA).reshape(nb, 6), analytic=True,
                               damped=_JOINT_DAMPED).reshape(nb, 2, 3)
            step = _parabola_step(d, h, active)
            step[:, 0] = step[:, 0].real
            w = w + step
            out = ~((w[:, 0].real >= lo) & (w[:, 0].real <= hi))  # (NaN: no bracket, or lost)
            active[:, 0] &= ~out
            if ((np.abs(step) <= 1e-7 * np.abs(w)) | ~active).all():
                break
    fu, fstar = w[:, 0].real / (2 * np.pi), w[:, 1] / (2 * np.pi)
    lost = np.nonzero(np.isfinite(chord) & ~active[:, 0])[0]
    if lost.size:
        fu[lost] = eigenfrequencies(bm if nb == 1 else bm.subset(lost), mode)[:, mode - 1]
    return np.where(np.isfinite(chord), fu, np.nan), fstar


#: Chebyshev nodes on [−1, 1] used to interpolate a determinant or a response across a bracket.
_CHEB_N = 16
_CHEB_NODES = np.cos(np.pi * (np.arange(_CHEB_N) + 0.5) / _CHEB_N)[::-1]
_CHEB_FIT = np.linalg.inv(np.polynomial.chebyshev.chebvander(_CHEB_NODES, _CHEB_N - 1))  # values -> coefficients
#: The interpolant is trusted where its last two coefficients are below this fraction of the largest
#: (rounding of the determinant leaves ~1e-11 at the third contact mode; truncation shows far above).
_CHEB_TAIL = 1e-9
#: Fine grid on [−1, 1] on which an interpolant is searched first, and the Taylor order used
#: around its points (the dropped term is ~ (1/512)⁶/6! of the interpolant's 6th derivative).
_FINE = np.linspace(-1.0, 1.0, 1025)
_TAYLOR = 6


@functools.cache
def _fine_tables() -> tuple[np.ndarray, np.ndarray]:
    """The Taylor table (N, K, 3·_TAYLOR) and the values' matrix (K, N) of the fine grid.

    Row j of the Taylor table maps Chebyshev coefficients c (K) to the coefficients of the
    interpolant's Taylor polynomial about the fine-grid point j and of its first two derivatives:
    column d·_TAYLOR + m holds (m + d)!/m! · d^(m+d) T_k/dt^(m+d) / (m + d)! (zero for m + d ≥ _TAYLOR),
    the coefficient of τ^m in d^d/dτ^d Σ_k c_k T_k(t_j + τ). Built on first use (not at import:
    start-up time matters)."""
    cheb = np.polynomial.chebyshev
    deriv = np.stack([cheb.chebval(_FINE, cheb.chebder(np.eye(_CHEB_N), k, axis=0)).T / math.factorial(k)
                      for k in range(_TAYLOR)])  # (_TAYLOR, N, K): d^k T/dt^k / k!
    shifted = np.zeros((_FINE.size, _CHEB_N, 3, _TAYLOR))
    for d in range(3):
        for m in range(_TAYLOR - d):
            shifted[:, :, d, m] = deriv[m + d] * (math.factorial(m + d) / math.factorial(m))
    return shifted.reshape(_FINE.size, _CHEB_N, 3 * _TAYLOR), np.ascontiguousarray(deriv[0].T)


def _chebyshev_fit(vals: np.ndarray):
    """Chebyshev coefficients (…, K) of the interpolant through values at :data:`_CHEB_NODES`, and
    whether it resolves them (the last two coefficients below :data:`_CHEB_TAIL` of the largest)."""
    c = vals @ _CHEB_FIT.T
    mag = np.abs(c)
    scale = mag.max(axis=-1)  # NaN where a coefficient is NaN: not resolved
    ok = np.isfinite(scale) & (mag[..., -2:].max(axis=-1) <= _CHEB_TAIL * scale)
    return c, ok


def _taylor(c: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Taylor coefficients (…, 3, _TAYLOR) of the interpolant with coefficients ``c`` (…, K) and of its
    first two derivatives about the fine-grid points ``j`` (…): valid within a fine-grid step."""
    return (c[..., None, :] @ _fine_tables()[0][j])[..., 0, :].reshape(j.shape + (3, _TAYLOR))


_POWERS = np.arange(float(_TAYLOR))
#: A Newton step on an interpolant (in units of half its interval) below this is the last one.
_LAST_TAU = 1e-9


def _poly(a: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The polynomials Σ_m a[..., d, m] τ^m at τ (…), shape (…, d): with a from :func:`_taylor`, P, P′, P″."""
    return (a @ (tau[..., None] ** _POWERS)[..., None])[..., 0]


def _clamp(v: np.ndarray, lo, hi) -> np.ndarray:
    """v limited to [lo, hi], NaN → lo (an iteration's undefined step stays inside its interval)."""
    return np.fmin(np.fmax(v, lo), hi)


def _chebyshev_root(vals: np.ndarray, iters: int = 8):
    """The root in (−1, 1) of the interpolant through real ``vals`` (…, K) at the Chebyshev nodes,
    which change sign across the interval; and whether the interpolant is trusted there.

    The first sign change on the fine grid brackets the root; Newton on the interpolant's Taylor
    polynomial about the bracket's left point, from the chord's root, kept inside the bracket. It
    stops after a step below :data:`_LAST_TAU`: Newton converges quadratically, so the error left
    is ~ |P″/P′| · step² ≲ 1e-16 of the interval.
    """
    c, ok = _chebyshev_fit(vals)
    fine = c @ _fine_tables()[1]
    sign = np.sign(fine)
    ok &= sign[..., 0] * sign[..., -1] < 0
    j = np.argmax(sign[..., 1:] * sign[..., :-1] <= 0, axis=-1)
    step = _FINE[1] - _FINE[0]
    flat = fine.reshape(-1, _FINE.size)
    rows, jf = np.arange(flat.shape[0]), j.ravel()
    f_lo, f_hi = flat[rows, jf].reshape(j.shape), flat[rows, jf + 1].reshape(j.shape)
    a = _taylor(c, j)[..., :2, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = _clamp(step * f_lo / (f_lo - f_hi), 0.0, step)
        for _ in range(iters):
            p = _poly(a, tau)
            tn = _clamp(tau - p[..., 0] / p[..., 1], 0.0, step)
            done = np.abs(tn - tau) <= _LAST_TAU
            tau = tn
            if done.all():
                break
    return _FINE[j] + tau, ok


def quality_factor(complex_frequency: np.ndarray) -> np.ndarray:
    """Q = |ω*| / (2 Im ω*) of a damped complex eigenfrequency ω* (Hz or rad/s); inf when undamped."""
    f = np.asarray(complex_frequency, complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f.imag > 0, np.abs(f) / (2 * f.imag), np.inf)


def complex_eigenfrequency(bm: BeamModel, f_start: np.ndarray, maxiter: int = 60) -> np.ndarray:
    """Damped eigenfrequency ω*/2π (complex Hz) near ``f_start``: root of the analytic determinant.

    Each iteration evaluates the determinant D at ω and ω ± h (h = 1e-4 |ω|) in one call and
    steps to the nearer root of the parabola through them (third-order convergence). It stops
    after a step below 1e-7 |ω|, whose remaining error is ~ (h/ω)² × step ≲ 1e-15 |ω|.
    """
    w = 2 * np.pi * np.asarray(f_start, complex)
    active = np.isfinite(w)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(maxiter):
            h = 1e-4 * np.abs(w)
            step = _parabola_step(bm.determinant(w[..., None] + h[..., None] * _PARABOLA, analytic=True), h, active)
            w = w + step
            if (np.abs(step) <= 1e-7 * np.abs(w)).all():
                break
    return w / (2 * np.pi)


def _parabola_step(d: np.ndarray, h: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The step from ω to the nearer root of the parabola through D at ω − h, ω, ω + h (``d`` (…, 3));
    0 where not ``active`` or undefined.

    step = −2 d0/(d1 ± √(d1² − 4 d0 d2)) with d1 = (dp − dm)/2h and d2 = (dp − 2 d0 + dm)/2h², i.e.
    −4h d0/(e1 ± √(e1² − 8 d0 e2)) with e1 = dp − dm, e2 = dp − 2 d0 + dm, the sign giving the larger
    denominator."""
    dm, d0, dp = d[..., 0], d[..., 1], d[..., 2]
    e1 = dp - dm
    root = np.sqrt(e1 * e1 - 8 * d0 * (dp - 2 * d0 + dm))
    den = np.where((e1 * root.conj()).real >= 0, e1 + root, e1 - root)  # the larger |e1 ± root|
    step = -4 * h * d0 / den
    return np.where(active & np.isfinite(step), step, 0)  # den = 0: no step


_PARABOLA = np.array([-1.0, 0.0, 1.0])


def _zoom_peak(point_abs, f_center, half_width, npts: int = 17, rounds: int = 5):
    """Frequency of the maximum of ``point_abs(f)`` (rows, n) within f_center ± half_width (zoom search)."""
    fc = np.asarray(f_center, float)
    hw = np.asarray(half_width, float)
    lo, hi = fc - hw, fc + hw
    best = fc
    rows = np.arange(fc.size)
    for _ in range(rounds):
        grid = lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, npts)[None, :]
        i = np.clip(np.argmax(point_abs(grid), axis=1), 1, npts - 2)
        best = grid[rows, i]
        step = (hi - lo) / (npts - 1)
        lo, hi = best - step, best + step
    # final parabolic step on |z|² around the best point
    a = point_abs(np.stack([best - step / 4, best, best + step / 4], axis=1)) ** 2
    den = a[:, 0] - 2 * a[:, 1] + a[:, 2]
    shift = np.where(den < 0, 0.5 * (a[:, 0] - a[:, 2]) / np.where(den != 0, den, 1) * step / 4, 0.0)
    return best + np.clip(shift, -step / 4, step / 4)


def damped_peak(bm: BeamModel, f_center: np.ndarray, half_width: np.ndarray, pole_hz: np.ndarray,
                x_over_l: float = 0.5, amplitudes: np.ndarray = PIEZO_UNIT) -> np.ndarray:
    """Frequency of the maximum of |z(x)| within f_center ± half_width near the pole ``pole_hz`` (ω*/2π, NaN: none).

    z(ω)·(ω − ω*) is analytic across the window (the mode's pole removed), so it is interpolated
    from one evaluation on Chebyshev nodes of the window and the peak of |z| is searched on the
    interpolant (a fine grid, then Newton). Rows where the interpolant does not resolve the
    samples are searched on the exact response instead (zoom search).
    """
    fc = np.asarray(f_center, float)
    hw = np.asarray(half_width, float)
    pole = np.asarray(pole_hz, complex)
    has_pole = np.isfinite(pole)  # NaN: no pole to remove
    pole = np.where(has_pole, pole, 0.0)
    nodes = (fc - hw)[:, None] + hw[:, None] * (1 + _CHEB_NODES)
    z = bm.fields(2 * np.pi * nodes if bm.batch_size > 1 else 2 * np.pi * nodes[0], np.array([float(x_over_l)]),
                  np.asarray(amplitudes, float)[None], (0,))[0][..., 0, 0].reshape(nodes.shape)
    c, ok = _chebyshev_fit(z * np.where(has_pole[:, None], nodes - pole[:, None], 1.0))

    # the maximum of A = |P|²/|u|² (P the interpolant of z·u, u = f − f* = u0 + u1 t, u1 real, so
    # Im u constant): first on the fine grid, then Newton on A′ ∝ Re(P̄ P′)|u|² − |P|² u1 Re u on
    # P's Taylor polynomial
    values = _fine_tables()[1]
    p_re, p_im = c.real @ values, c.imag @ values
    u_im2 = np.where(has_pole, pole.imag ** 2, 1.0)[:, None]  # (Im u)², 1 without a pole (u = 1)
    u1 = np.where(has_pole, hw, 0.0)
    u_re = np.where(has_pole, fc - pole.real, 0.0)[:, None] + u1[:, None] * _FINE  # Re(f − f*)
    fine = (p_re * p_re + p_im * p_im) / (u_re * u_re + u_im2)
    j_max = np.argmax(np.fmax(fine, -1.0), axis=-1)  # NaN never wins
    j = np.minimum(np.maximum(j_max, 1), _FINE.size - 2)
    rows = np.arange(j.size)
    u0, u_im2 = u_re[rows, j], u_im2[:, 0]
    a = _taylor(c, j)
    step = _FINE[1] - _FINE[0]
    # from the vertex of the parabola through the fine grid's A at j − 1, j, j + 1 (within the step)
    am, a0, ap = fine[rows, j - 1], fine[rows, j], fine[rows, j + 1]
    curv = am - 2 * a0 + ap
    tau = np.where(curv < 0, _clamp(0.5 * step * (am - ap) / np.where(curv < 0, curv, -1.0), -step, step), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(8):
            pd = _poly(a, tau)
            p, dp, d2p = pd[:, 0], pd[:, 1], pd[:, 2]
            ur = u0 + u1 * tau
            au2, ap2 = ur * ur + u_im2, np.abs(p) ** 2
            pc = p.conj()
            n0 = (pc * dp).real * au2 - ap2 * u1 * ur
            n1 = (np.abs(dp) ** 2 + (pc * d2p).real) * au2 - ap2 * u1 * u1
            tn = np.where(n1 < 0, _clamp(tau - n0 / n1, -step, step), tau)  # a maximum only
            done = np.abs(tn - tau) <= _LAST_TAU  # (quadratic convergence: ~step² left)
            tau = tn
            if done.all():
                break
    # a maximum on the window's edge (the peak lies outside it, e.g. Q near 1/√2) stays there
    out = fc + hw * np.where(j_max == j, _FINE[j] + tau, _FINE[j_max])
    bad = np.nonzero(~ok)[0]
    if bad.size:
        sub = bm if bm.batch_size == 1 else bm.subset(bad)

        def exact_abs(f):
            return np.abs(sub.point_fields(2 * np.pi * f, x_over_l, amplitudes)[0])

        out[bad] = _zoom_peak(exact_abs, fc[bad], hw[bad])
    return out


def resonances(bm: BeamModel, x_over_l: float = 0.5, mode: int = 1) -> list[Resonance]:
    """Contact resonance ``mode`` (1 = first contact mode) for every batch entry of ``bm``.

    The peak is searched in |z(x_over_l)| under piezo drive; for mode 2 at mid-lever (a node of
    the second mode is close by) pass another position, e.g. 0.3.
    """
    if not ((bm.k1 > 0).any() or (bm.c1 > 0).any()):
        raise ResonanceNotFoundError(
            "the piezo drive couples through the normal contact (k1, c1); with k1 = c1 = 0 there is "
            "no contact resonance to find"
        )
    if mode not in (1, 2, 3):
        raise ParameterError(f"mode must be 1, 2 or 3, got {mode!r}")
    fu, fstar = _mode_roots(bm, mode)
    if not np.isfinite(fu).all():
        raise ResonanceNotFoundError(f"could not bracket contact mode {mode}")
    q = quality_factor(fstar)
    ok = np.isfinite(fstar) & (np.abs(fstar.real - fu) < 0.5 * fu)
    fr = np.where(ok, fstar.real, fu)
    q_ok = np.isfinite(q)
    hw = np.where(q_ok & ok, np.minimum(4 * fr / (2 * np.where(q_ok, q, 1)), 0.4 * fr), 1e-6 * fr)
    fcr = damped_peak(bm, fr, hw, np.where(ok, fstar, np.nan), x_over_l)
    no_peak = q < MIN_PEAK_Q
    fcr = np.where(no_peak, np.nan, fcr)
    return [Resonance(a, b, c, d, NO_PEAK_NOTE if e else "")
            for a, b, c, d, e in zip(fcr.tolist(), fu.tolist(), q.tolist(), fstar.tolist(), no_peak.tolist())]
