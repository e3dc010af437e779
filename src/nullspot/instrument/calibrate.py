"""Probe calibration from measured resonances — what a user does before trusting any prediction.

- Free lever, first and second flexural modes (f1, f2) with the spring constant k known (EI =
  kL³/3): the lever mass m and tip mass m_T follow from matching both undamped eigenfrequencies
  (the tip mass lowers the modes by different amounts).
- Air damping: for the mass-proportional damping of Eq. S1 every mode has ω* = ig/2 ± √(ω_n² −
  g²/4), so Q_n = ω_n/g exactly and g = ω_1/Q_1; the second mode's Q is a consistency check.
- A measured contact resonance f_CR (and Q) with a chosen k2/k1: k1 from f_CR (monotonic in k1),
  then the contact dashpot c1 from Q.
"""

from __future__ import annotations

import math
import numpy as np
from scipy.optimize import brentq, least_squares

from ..contact import Contact
from ..errors import NullspotError, ParameterError
from ..probe import BETA1_L, Probe
from ..resonance import eigenfrequencies, resonances
from ..solver import BeamModel


class CalibrationError(NullspotError, ValueError):
    """The measurements cannot be matched by the model."""


def _free_modes(probe: Probe) -> np.ndarray:
    bm = BeamModel(probe.replace(air_damping=0.0), Contact(normal_stiffness=0.0, normal_damping=0.0), "m3")
    return eigenfrequencies(bm, 2)[0]


def calibrate_free(probe: Probe, f1_hz: float, f2_hz: float | None = None, q1: float | None = None,
                   q2: float | None = None) -> dict:
    """Lever mass, tip mass (needs f2) and air damping (needs Q1) from free resonances."""
    if not (f1_hz > 0 and math.isfinite(f1_hz)):
        raise ParameterError("f1_hz must be a positive frequency")
    base = probe.replace(mass=None, free_resonance=f1_hz, tip_mass=0.0)
    out: dict = {}
    if f2_hz is None:
        m, mt = base.lever_mass, 0.0
    else:
        ratio_free = _free_modes(base)[1] / _free_modes(base)[0]
        if not f2_hz / f1_hz >= ratio_free * (1 - 1e-9):
            raise CalibrationError(
                f"f2/f1 = {f2_hz / f1_hz:.4f} is below the tip-mass-free ratio {ratio_free:.4f}: a tip mass can only "
                "raise it (it lowers f1 most); check the mode identification or the geometry")

        def resid(p):
            pr = probe.replace(mass=math.exp(p[0]), free_resonance=None, tip_mass=math.exp(p[1]))
            f = _free_modes(pr)
            return [f[0] / f1_hz - 1, f[1] / f2_hz - 1]

        m0 = base.lever_mass
        lm = math.log(m0)
        sol = least_squares(resid, [lm, lm + math.log(1e-2)], bounds=([lm - 3, lm - 25], [lm + 3, lm + 2]),
                            xtol=1e-15, ftol=1e-15, gtol=1e-15)
        m, mt = math.exp(sol.x[0]), math.exp(sol.x[1])
        if mt < 1e-9 * m:
            mt = 0.0
        out["residual_f"] = [float(v) for v in sol.fun]
    calibrated = probe.replace(mass=m, free_resonance=None, tip_mass=mt)
    g = probe.air_damping
    if q1 is not None:
        if q1 <= 0:
            raise ParameterError("q1 must be > 0")
        w1 = 2 * math.pi * _free_modes(calibrated)[0]
        g = w1 / q1
        calibrated = calibrated.replace(air_damping=g)
        if q2 is not None:
            out["q2_predicted"] = 2 * math.pi * _free_modes(calibrated)[1] / g
            out["q2_measured"] = q2
    out.update({"mass_kg": m, "tip_mass_kg": mt, "air_damping_per_s": g,
                "beta1_l": BETA1_L, "probe": calibrated})
    return out


def calibrate_contact(probe: Probe, f_cr_hz: float, q_cr: float | None = None, k2_ratio: float = 1.0,
                      model: str = "m4", tip_model: str = "cone-full", bounds: tuple[float, float] = (1.0, 1e9)) -> dict:
    """k1 (with k2 = k2_ratio·k1) from a measured contact resonance, then c1 from its Q."""
    if not (f_cr_hz > 0 and math.isfinite(f_cr_hz)):
        raise ParameterError("f_cr_hz must be a positive frequency")

    def contact(k, c1=0.0):
        return Contact(normal_stiffness=k, lateral_ratio=k2_ratio, normal_damping=c1, tip_model=tip_model)

    def f_of(logk):
        bm = BeamModel(probe.replace(air_damping=0.0), contact(math.exp(logk)), model)
        return eigenfrequencies(bm, 1)[0, 0] - f_cr_hz

    a, b = math.log(bounds[0]), math.log(bounds[1])
    fa, fb = f_of(a), f_of(b)
    if fa * fb > 0:
        lo, hi = fa + f_cr_hz, fb + f_cr_hz
        raise CalibrationError(f"f_CR = {f_cr_hz / 1e3:.2f} kHz is outside what this probe and contact model reach "
                               f"({lo / 1e3:.2f}–{hi / 1e3:.2f} kHz for k1 in {bounds[0]:g}–{bounds[1]:g} N/m)")
    k1 = math.exp(brentq(f_of, a, b, xtol=1e-12))
    out = {"k1_n_per_m": k1, "k2_n_per_m": k2_ratio * k1, "model": model, "tip_model": tip_model}
    if q_cr is not None:
        if q_cr <= 0:
            raise ParameterError("q_cr must be > 0")

        def q_of(logc):
            return resonances(BeamModel(probe, contact(k1, math.exp(logc)), model))[0].q_factor - q_cr

        q_air = resonances(BeamModel(probe, contact(k1, 0.0), model))[0].q_factor
        if q_cr >= q_air:
            raise CalibrationError(f"Q = {q_cr:g} is above the air-damping limit Q = {q_air:.1f} of this contact")
        # Q falls with c1 until the dashpot starts to act as a stiff link and Q rises again: take the
        # first (physical, weakly damped) branch from a coarse batched scan, then refine
        grid = np.geomspace(1e-10, 1e-1, 28)
        bm = BeamModel(probe, contact(k1), model, normal_stiffness=np.full(grid.size, k1),
                       lateral_stiffness=np.full(grid.size, k2_ratio * k1), normal_damping=grid)
        qs = np.array([r.q_factor for r in resonances(bm)])
        below = np.nonzero(qs < q_cr)[0]
        if below.size == 0 or below[0] == 0:
            raise CalibrationError(f"no contact damping gives Q = {q_cr:g} (lowest reachable Q ≈ {qs.min():.2f})")
        j = below[0]
        c1 = math.exp(brentq(q_of, math.log(grid[j - 1]), math.log(grid[j]), xtol=1e-10))

        # the measured f_CR is the damped peak: refine k1 and c1 together on (peak, Q)
        def joint(p):
            r = resonances(BeamModel(probe, contact(math.exp(p[0]), math.exp(p[1])), model))[0]
            return [r.natural_frequency / f_cr_hz - 1, r.q_factor / q_cr - 1]  # finite also without a peak

        lk, lc = math.log(k1), math.log(c1)
        sol = least_squares(joint, [lk, lc], bounds=([lk - 1, lc - 1], [lk + 1, lc + 1]), xtol=1e-13, ftol=1e-13)
        k1, c1 = math.exp(sol.x[0]), math.exp(sol.x[1])
        out.update({"k1_n_per_m": k1, "k2_n_per_m": k2_ratio * k1, "c1_n_s_per_m": c1, "q_air_limit": q_air,
                    "residual": [float(v) for v in sol.fun]})
    return out
