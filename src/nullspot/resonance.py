"""Contact resonance: undamped eigenfrequencies, complex eigenvalue (Q) and the damped peak.

The first contact mode is bracketed from below by scanning the sign of the undamped system
determinant (it is real and changes sign at each eigenfrequency), refined by a bracketed
(Illinois) iteration, then the damped complex eigenfrequency ω* is found by a secant iteration
on the analytic determinant started there, Q = |ω*|/(2 Im ω*). The contact-resonance frequency
f_CR is the peak of the piezo-driven displacement at mid-lever searched only within a few
line widths of Re ω* — never a global maximum over a wide band, where a higher mode can be taller.

All routines are vectorised over a batch of contact stiffnesses (a :class:`BeamModel` whose
stiffness arrays are 1-D).
"""

from __future__ import annotations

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


def eigenfrequencies(bm: BeamModel, n_modes: int = 1) -> np.ndarray:
    """Undamped eigenfrequencies (Hz) of the first ``n_modes`` modes, shape (batch, n_modes).

    The scan starts well below the lowest mode the lever can have (20× below
    :func:`tip_mass_lower_bound`, which a contact only raises) and stops above the n-th
    clamped–clamped mode of the solved span, the stiffest boundary condition a contact can impose.
    """
    if not 1 <= n_modes <= len(_BETA_CC):
        raise ParameterError(f"n_modes must be in 1..{len(_BETA_CC)}, got {n_modes!r}")
    bu = bm.undamped()
    nb = bm.batch_size
    f_free = bm.probe.free_resonance_hz
    span = bm.layout.contact
    f_hi = 1.3 * f_free * (_BETA_CC[n_modes - 1] / (BETA1_L * span)) ** 2
    f_hi = min(f_hi, 0.999 * bu.max_frequency())
    f_lo = 0.05 * tip_mass_lower_bound(bm.probe)
    # 5 % steps: contact modes of a cantilever are never that close (f2/f1 > 2.5)
    grid = np.geomspace(f_lo, f_hi, int(math.log(f_hi / f_lo) / math.log(1.05)) + 2)
    det = bu.determinant(2 * np.pi * np.broadcast_to(grid, (nb, grid.size))).real
    sgn = np.sign(det)
    change = sgn[:, 1:] * sgn[:, :-1] < 0
    out = np.full((nb, n_modes), np.nan)
    for m in range(n_modes):
        has = change.sum(axis=1) > m
        if not np.any(has):
            continue
        idx = np.argmax(np.cumsum(change, axis=1) > m, axis=1)
        rows = np.nonzero(has)[0]
        lo, hi = grid[idx[rows]], grid[idx[rows] + 1]
        flo, fhi = det[rows, idx[rows]], det[rows, idx[rows] + 1]
        sub = bu.subset(rows)

        def fun(f, sub=sub):
            return sub.determinant(2 * np.pi * f).real

        out[rows, m] = _illinois(fun, lo, hi, flo, fhi)
    return out


def quality_factor(complex_frequency: np.ndarray) -> np.ndarray:
    """Q = |ω*| / (2 Im ω*) of a damped complex eigenfrequency ω* (Hz or rad/s); inf when undamped."""
    f = np.asarray(complex_frequency, complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f.imag > 0, np.abs(f) / (2 * f.imag), np.inf)


def complex_eigenfrequency(bm: BeamModel, f_start: np.ndarray, maxiter: int = 60) -> np.ndarray:
    """Damped eigenfrequency ω*/2π (complex Hz) near ``f_start``, by secant iteration."""
    f0 = np.asarray(f_start, complex)
    w0 = 2 * np.pi * f0
    w1 = w0 * (1 + 1e-5) + 1j * 1e-5 * np.abs(w0)
    d0 = bm.determinant(w0, analytic=True)
    d1 = bm.determinant(w1, analytic=True)
    for _ in range(maxiter):
        denom = d1 - d0
        step = np.where(denom != 0, d1 * (w1 - w0) / np.where(denom != 0, denom, 1), 0)
        w0, d0 = w1, d1
        w1 = w1 - step
        if np.all(np.abs(step) <= 1e-14 * np.abs(w1)):
            break
        d1 = bm.determinant(w1, analytic=True)
    return w1 / (2 * np.pi)


def damped_peak(bm: BeamModel, f_center: np.ndarray, half_width: np.ndarray,
                x_over_l: float = 0.5, amplitudes: np.ndarray = PIEZO_UNIT) -> np.ndarray:
    """Frequency of the maximum of |z(x)| within f_center ± half_width (vectorised zoom search)."""
    fc = np.asarray(f_center, float)
    hw = np.asarray(half_width, float)
    lo, hi = fc - hw, fc + hw
    npts = 17
    best = fc
    for _ in range(5):
        grid = lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, npts)[None, :]
        z = bm.point_fields(2 * np.pi * grid, x_over_l, amplitudes)[0]
        a = np.abs(z)
        i = np.clip(np.argmax(a, axis=1), 1, npts - 2)
        rows = np.arange(grid.shape[0])
        best = grid[rows, i]
        step = (hi - lo) / (npts - 1)
        lo, hi = best - step, best + step
    # final parabolic step on |z|² around the best point
    grid = np.stack([best - step / 4, best, best + step / 4], axis=1)
    a = np.abs(bm.point_fields(2 * np.pi * grid, x_over_l, amplitudes)[0]) ** 2
    den = a[:, 0] - 2 * a[:, 1] + a[:, 2]
    shift = np.where(den < 0, 0.5 * (a[:, 0] - a[:, 2]) / np.where(den != 0, den, 1) * step / 4, 0.0)
    return best + np.clip(shift, -step / 4, step / 4)


def resonances(bm: BeamModel, x_over_l: float = 0.5, mode: int = 1) -> list[Resonance]:
    """Contact resonance ``mode`` (1 = first contact mode) for every batch entry of ``bm``.

    The peak is searched in |z(x_over_l)| under piezo drive; for mode 2 at mid-lever (a node of
    the second mode is close by) pass another position, e.g. 0.3.
    """
    if not np.any(np.broadcast_to(bm.k1, (bm.batch_size,)) > 0) and not np.any(bm.c1 > 0):
        raise ResonanceNotFoundError(
            "the piezo drive couples through the normal contact (k1, c1); with k1 = c1 = 0 there is "
            "no contact resonance to find"
        )
    if mode not in (1, 2, 3):
        raise ParameterError(f"mode must be 1, 2 or 3, got {mode!r}")
    fu = eigenfrequencies(bm, mode)[:, mode - 1]
    if np.any(~np.isfinite(fu)):
        raise ResonanceNotFoundError(f"could not bracket contact mode {mode}")
    fstar = complex_eigenfrequency(bm, fu)
    q = quality_factor(fstar)
    ok = np.isfinite(fstar) & (np.abs(fstar.real - fu) < 0.5 * fu)
    fr = np.where(ok, fstar.real, fu)
    hw = np.where(np.isfinite(q) & ok, np.minimum(4 * fr / (2 * np.where(np.isfinite(q), q, 1)), 0.4 * fr),
                  1e-6 * fr)
    fcr = damped_peak(bm, fr, hw, x_over_l)
    no_peak = q < MIN_PEAK_Q
    fcr = np.where(no_peak, np.nan, fcr)
    return [Resonance(float(a), float(b), float(c), complex(d), NO_PEAK_NOTE if e else "")
            for a, b, c, d, e in zip(fcr, fu, q, fstar, no_peak)]
