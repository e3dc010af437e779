"""Fit the beam model to a measured spectrogram (positions × frequencies, complex response).

Model (paper Eqs. S1–S18 through :func:`nullspot.instrument.detection.detect`)::

    S(p, f) = a · [Z_piezo(x(p), f) + r · Z_es(x(p), f)] + s0,      x(p) = L − origin + p

with Z the spot-averaged detected responses to the piezo drive and to the body-electrostatic drive,
p the stage position (µm), a the complex instrument gain, r the electrostatic/piezo drive ratio
(``drive_ratio``) and s0 a complex detector offset (electrical cross-talk, the same at every
position). a, a·r and s0 enter linearly and are eliminated at every step (variable projection).
The nonlinear parameters are ln k* (isotropic contact springs through the tip cone, k2 = k2_ratio·k1),
ln c1 (contact dashpot), the stage origin (distance of stage position 0 from the free end, µm) and,
unless the probe is calibrated, ln f_free (the lever's free resonance, i.e. its mass).

Start values come from the data: the per-position DHO fits (:func:`nullspot.experiment.branches.fit_branches`)
give the measured peak f_CR and Q, and the crossing of the antiresonance branch with the resonance
the measured null (the D-NS, paper Fig. 2a). Unless the probe is calibrated these fix a long
shallow valley of models, ln k* ↦ (ln f_free, ln c1, origin), that keep the resonance, its Q and
the null in place (:func:`_valley`: exact scalings of Eqs. S1–S2 give every point of it from one
batched solve at the probe's own f_free); candidates along it at f_free ±20 % around the probe's
(the Multi75E-G tolerance) are scored on a subset of tunes, the best three are refined with
Levenberg–Marquardt on the variable-projection residual in offsets from the valley (it crosses the
valley instead of crawling along it), on the subset and then on every tune, at the tunes' full
frequency resolution in ±``window_line_widths`` line widths (f_CR/Q) around the resonance. With a
calibrated probe file k*, c1 come from :func:`nullspot.instrument.calibrate.estimate_contact`. A
contact drifting along the sweep (the shared pole's drift along it significant, :data:`DRIFT_Z`)
gets one k* per tune. Weights: the measured noise of every tune
(:func:`nullspot.experiment.noise.tune_noise`), σ = √(σ0² + ε²|H|²) per point — a white floor σ0 from
second differences outside that window and a signal-proportional part ε from a free oscillator's
residual inside it (real tunes carry ε ≈ 0.65 %, 5–12 σ0 at the peak). Covariance (Jᵀ J)⁻¹ from the
refinement's own Jacobian at its solution (Birge-scaled by χ²ᵣ when χ²ᵣ > 1); the operating points
D-NS, S-NS, D-ESBS, S-ESBS of :func:`nullspot.nulls.operating_points_batch` of the fitted probe
(mean k*), in the stage coordinate, carry delta-method 95 % intervals.

Speed: the spot-averaged response is linear in the beam solution's state with a basis that does not
depend on the contact (:func:`nullspot.instrument.detection.spot_basis`), so every step in k* or c1
is one batched 2×2 solve over (tune, frequency); the basis is rebuilt only when f_free or the
origin move. The spot's cut at the free end is continuous in the spot position
(:func:`nullspot.spot.lever_coverage`): with samples dropping out one at a time χ² was a staircase
in the origin, on whose steps the fit stopped (a false minimum at k* +15 % for the default preset at
4000 nN with tunes up to 1 µm from the free end).

The fit judges itself (``ok``/``reasons``): a parameter at its bound, a model resonance more than
one line width from the measured peak at any position, or χ²ᵣ above ``chi2_max`` is a failed fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ..contact import Contact
from ..drive import Drive
from ..errors import NullspotError, ParameterError
from ..probe import Probe
from .detection import DETECTIONS, detect_with_basis, spot_basis
from .stage import lever_position_m, stage_position_um

__all__ = ["CHI2_MAX", "FitError", "SweepFit", "fit_sweep", "plot_fit"]

#: χ²ᵣ above this fails the fit: the residual rms is then > √2 × the measured noise, i.e. the model
#: misses structure well above what noise (χ²ᵣ = 1 ± √(2/dof), dof ≳ 200) can explain.
CHI2_MAX = 2.0
Z95 = 1.959963984540054
N_REFINED_STARTS = 3  # starts refined on the subset before the whole-sweep refinement
#: a contact drifting along the sweep (one k* per tune is then fitted): the shared pole's drift
#: (:func:`nullspot.experiment.branches.contact_resonance`) differs from zero by more than this
#: many standard errors. Without drift the realistic virtual sweeps give |z| ≤ 2.5 (12 sweeps),
#: with the preset's drift 310–640, the real sample 414.
DRIFT_Z = 4.0
#: fallback when the shared pole is not available: per-tune peaks whose scatter about their
#: weighted mean exceeds this reduced χ². Per-tune peaks scatter ~4× their own errors without
#: drift (their background bias, see ``contact_resonance``), so this rule fires on most sweeps.
DRIFT_CHI2 = 4.0
POINTS = ("d_ns", "s_ns", "d_esbs", "s_esbs")
#: the fitted contact dashpot's range (N·s/m)
C1_BOUNDS = (1e-9, 1e-1)


class FitError(NullspotError, ValueError):
    """The spectrogram cannot be fitted (bad input, or no start value from the data)."""


class FitFailed(NullspotError, RuntimeError):
    """A fit that ran but does not describe the data (``ok`` false): the CLI's non-zero exit."""


def load_sweep(paths, log=None) -> xr.Dataset:
    """The spectrogram of a sweep folder (or tune files) for :func:`fit_sweep`, checked for what a
    fit needs: ≥ 3 positions, one frequency window for every tune, a log that matches the files.
    Amplitudes in metres through the log's (or notes') InvOLS when every tune has one."""
    from pathlib import Path

    from ..experiment import spectrogram
    from ..experiment.io import load_tunes

    paths = [Path(p) for p in paths]
    for p in paths:
        if not p.exists():
            raise FitError(f"{p} does not exist")
    if log is not None and not Path(log).is_file():
        raise FitError(f"--log {log}: no such file")
    sf = load_tunes([str(p) for p in paths], log=None if log is None else str(log), strict=True)
    n = len(sf.tunes)
    if n < 3:
        raise FitError(f"fit-sweep needs tunes at ≥ 3 positions, found {n} in {', '.join(map(str, paths))}")
    f_ref = sf.tunes[0]["frequency"].values
    for t, p in zip(sf.tunes[1:], sf.paths[1:]):
        fk = t["frequency"].values
        if fk.size != f_ref.size or not np.allclose(fk, f_ref, rtol=1e-6, atol=0):
            raise FitError(f"tune {p.name} spans {fk[0] / 1e3:.3f}–{fk[-1] / 1e3:.3f} kHz in {fk.size} points, "
                           f"{sf.paths[0].name} {f_ref[0] / 1e3:.3f}–{f_ref[-1] / 1e3:.3f} kHz in {f_ref.size}: "
                           "a sweep fit needs one frequency window for every tune")
    pos = np.asarray(sf.positions_um, float)
    if np.unique(pos).size != pos.size:
        raise FitError("two tunes share a laser position: check the log against the files")
    inv = np.asarray(sf.invols_m_per_v, float)
    metres = bool(np.all(np.isfinite(inv) & (inv > 0)))
    return spectrogram(sf.tunes, pos, invols_m_per_v=inv if metres else None, to_metres=metres)


@dataclass
class SweepFit:
    """Result of :func:`fit_sweep`; :meth:`to_dict` is fit-sweep's JSON contract (issue #10)."""

    ok: bool
    reasons: list[str]
    names: list[str]
    values: dict[str, float]
    errors: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    covariance: np.ndarray
    gain: complex
    drive_ratio: complex
    offset: complex
    chi2_reduced: float
    dof: int
    noise_sigma: np.ndarray  # white floor σ0 per position (per component), data units
    f_cr_hz: float
    q: float
    measured: dict[str, np.ndarray]  # per position: resonance_hz, q, valid
    window_hz: tuple[float, float]
    conjugate: bool
    probe: Probe
    contact: Contact
    model: str
    detection: str
    spot_diameter_um: float
    points: dict[str, Any] = field(default_factory=dict)
    noise_relative: np.ndarray | None = None  # ε per position: σ = √(σ0² + ε²|H|²) (experiment/noise.py)

    @property
    def k_per_position(self) -> np.ndarray:
        """Fitted contact stiffness k* (N/m) at each tune (a drifting contact)."""
        n = self.measured["position_um"].size
        if "ln_k_1" not in self.values:
            return np.full(n, math.exp(self.values["ln_k_0"]))
        return np.exp(np.array([self.values[f"ln_k_{i}"] for i in range(n)]))

    @property
    def k_star(self) -> float:
        """Geometric mean of :attr:`k_per_position`: the contact of the predicted operating points."""
        return float(np.exp(np.mean(np.log(self.k_per_position))))

    @property
    def origin_from_end_um(self) -> float:
        """Fitted stage origin: distance of stage position 0 from the free end (µm)."""
        return self.values["origin_um"]

    def response(self, positions_um, frequencies) -> np.ndarray:
        """Fitted model (position, frequency) in the data's units and phase convention."""
        pos = np.asarray(positions_um, float)
        mp = self.measured["position_um"]
        k = np.exp(np.interp(pos, mp, np.log(self.k_per_position)))
        zp, ze = _basis(self.probe, self.contact, self.model, self.detection, self.spot_diameter_um,
                        self.origin_from_end_um, pos, np.asarray(frequencies, float), k)
        m = self.gain * (zp + self.drive_ratio * ze) + self.offset
        return np.conj(m) if self.conjugate else m

    def to_dict(self) -> dict[str, Any]:
        """The ``fit-sweep --json`` object: ``ok``, ``reasons``, the fitted parameters and the predicted
        points in the stage coordinate with their 95 % intervals (``*_ci_um``); NaN → None."""
        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        d: dict[str, Any] = {
            "ok": bool(self.ok),
            "k_star_n_per_m": self.k_star,
            "c1_n_s_per_m": math.exp(self.values["ln_c1"]),
            "f_free_hz": self.probe.free_resonance_hz,
            "origin_from_end_um": self.origin_from_end_um,
            "drive_ratio": [float(self.drive_ratio.real), float(self.drive_ratio.imag)],
            "f_cr_hz": num(self.f_cr_hz),
            "q": num(self.q),
            "chi2_reduced": num(self.chi2_reduced),
        }
        for name in POINTS:
            p = self.points.get(name, {})
            d[f"{name}_um"] = num(p.get("value"))
            d[f"{name}_ci_um"] = p.get("ci")
        d["reasons"] = list(self.reasons)
        d["noise_sigma"] = [float(s) for s in self.noise_sigma]
        rel = np.zeros(len(self.noise_sigma)) if self.noise_relative is None else self.noise_relative
        d["noise_relative"] = [float(e) for e in rel]
        d["k_star_per_position_n_per_m"] = [float(v) for v in self.k_per_position]
        d["stderr"] = {n: num(self.errors[n]) for n in self.names}
        d["dof"] = int(self.dof)
        d["window_hz"] = [float(self.window_hz[0]), float(self.window_hz[1])]
        d["measured_resonance_hz"] = [num(v) for v in self.measured["resonance_hz"]]
        d["measured_q"] = [num(v) for v in self.measured["q"]]
        d["point_kinds"] = {n: self.points.get(n, {}).get("kind") for n in POINTS}
        d["detection"] = self.detection
        return d


_DRIVES = {"p": Drive(sample_normal=1e-12), "e": Drive.body_electrostatic(1.0, 1.0)}


def _basis(probe, contact, model, detection, spot_um, origin_um, pos_um, f, k_per_position=None, spot=None):
    """(Z_piezo, Z_es), each (position, frequency); ``k_per_position``: k* at each tune; ``spot``: the
    :func:`~nullspot.instrument.detection.spot_basis` of (probe, origin, positions, f) if already known."""
    if spot is None:
        x = lever_position_m(probe.length, origin_um, pos_um)
        spot = spot_basis(probe, contact, model, detection, spot_um, f, x)
    d = detect_with_basis(spot, probe, contact, model, f, _DRIVES, normal_stiffness=k_per_position)
    return d["p"].T, d["e"].T


class _Valley:
    """The family of models that keep the measured contact resonance, its Q and the measured null in
    place: ln k* ↦ (ln f_free, ln c1, stage origin), the long shallow valley of the fit.

    Parametrised by ln k*, not by ln f_free: near the pinned-contact limit k* grows without bound
    while f_free hardly moves, so ln k*(ln f_free) has a vertical asymptote no smooth curve in
    ln f_free can follow (a quadratic through a few nodes misled the refinement into a second
    minimum, issue #10), while ln f_free(ln k*) flattens smoothly. The curves are natural cubic
    splines through exact model values (:func:`_valley`), continued linearly beyond their nodes.
    """

    def __init__(self, x: np.ndarray, ln_ff: np.ndarray, ln_c1: np.ndarray, origin: np.ndarray):
        from scipy.interpolate import CubicSpline

        self.x = np.asarray(x, float)
        self._spline = CubicSpline(self.x, np.stack([ln_ff, ln_c1, origin], axis=1), bc_type="natural")
        self._ends = [(e, self._spline(e), self._spline(e, 1)) for e in (self.x[0], self.x[-1])]

    def __call__(self, x: float, nu: int = 0) -> np.ndarray:
        """(ln f_free, ln c1, origin) at ln k* = x (``nu`` = 1: their derivatives)."""
        for (e, v, d), outside in zip(self._ends, (x < self.x[0], x > self.x[-1])):
            if outside:
                return d.copy() if nu else v + d * (x - e)
        return self._spline(x, nu)

    def x_of_ln_ff(self, ln_ff: float) -> float | None:
        """ln k* on the valley where ln f_free = ``ln_ff`` (None outside the tabulated valley)."""
        xs = np.linspace(self.x[0], self.x[-1], 400)
        y = self._spline(xs)[:, 0]
        order = np.argsort(y)
        if not (y[order[0]] <= ln_ff <= y[order[-1]]):
            return None
        return float(np.interp(ln_ff, y[order], xs[order]))


def _valley(probe: Probe, template: Contact, model: str, detection: str, f0: float, q0: float,
            p_ns: float | None, origin_default: float, ff_bounds: tuple[float, float], quasistatic_hz: float):
    """The :class:`_Valley` of a measured peak (f0, Q q0) and null at stage position ``p_ns``; None if
    the peak cannot be reached with any f_free in ``ff_bounds`` and k* in [1, 1e7] N/m.

    Exact scalings of the beam equation (Eq. S1–S2, no tip mass) give every valley point from one
    batched solve at the probe's own f_free₀: λ = m L³ω²/EI with k* in units of EI/L³ does not
    depend on the mass, so the undamped contact resonance is f_free·G(k*) and f_free = f0/G(k*); a
    dashpot c at f_free₀ (resonance ω_k) is the dashpot c·ω_k/ω0 at the valley point (resonance
    ω0 = 2π f0) with the same complex λ, so 1/Q = g/ω0 + c1 s(k*) ω0/ω_k (g the air damping rate,
    s = ∂(1/Q)/∂c at f_free₀) gives c1; and the null's distance from the free end, a property of
    the mode shape (λ), gives the origin = p_ns + that distance.
    """
    from ..nulls import operating_points_batch
    from ..resonance import eigenfrequencies, resonances
    from ..solver import BeamModel

    ratio = template.k2 / template.normal_stiffness if template.normal_stiffness > 0 else 0.0
    ff0 = probe.free_resonance_hz
    quiet = probe.replace(air_damping=0.0)

    def beams(p, ks, cs=0.0):
        return BeamModel(p, template, model, normal_stiffness=ks, lateral_stiffness=ratio * ks,
                         normal_damping=np.broadcast_to(cs, ks.shape))

    def gain(ks):  # f_CR(k*)/f_free, undamped
        g = eigenfrequencies(beams(quiet, ks), 1)[:, 0] / ff0
        return g if np.all(np.isfinite(g)) and np.all(np.diff(g) > 0) else None

    coarse = np.geomspace(1.0, 1e7, 29)  # 4 per decade
    g = gain(coarse)
    if g is None:
        return None
    ln_ff = math.log(f0) - np.log(g)  # falls with k*
    x = np.log(coarse)
    lo, hi = math.log(ff_bounds[0]), math.log(ff_bounds[1])
    if not (ln_ff[-1] < hi and ln_ff[0] > lo):
        return None
    x_lo = float(np.interp(-hi, -ln_ff, x)) if ln_ff[0] > hi else x[0]
    x_hi = float(np.interp(-lo, -ln_ff, x)) if ln_ff[-1] < lo else x[-1]
    ks = np.exp(np.linspace(x_lo, x_hi, 32))
    g = gain(ks)
    if g is None:
        return None
    w0, wk = 2 * math.pi * f0, 2 * math.pi * ff0 * g
    c_t = 1e-6 * np.maximum(ks, 1.0) / 300.0
    q_t = np.array([r.q_factor for r in resonances(beams(quiet, ks, c_t))])
    need = max(1.0 / q0 - probe.air_damping / w0, 1e-6 / q0)
    c1 = need * c_t * q_t * wk / w0  # s = 1/(q_t c_t)
    c1 = np.clip(np.where(np.isfinite(c1), c1, C1_BOUNDS[1]), *C1_BOUNDS)  # where c barely damps (k* → 0)
    origin = np.full(ks.size, origin_default)
    if p_ns is not None:
        ops = operating_points_batch(beams(probe, ks, c1 * w0 / wk), quasistatic_hz=quasistatic_hz)
        d = np.array([(o.d_ns if detection == "displacement" else o.s_ns) for o in ops])
        end = np.array([pt.from_end_um if pt.kind != "none" else math.nan for pt in d])
        ok = np.isfinite(end)
        if ok.sum() >= 4:
            origin = p_ns + np.interp(np.log(ks), np.log(ks[ok]), end[ok])
    return _Valley(np.log(ks), math.log(f0) - np.log(g), np.log(c1), origin)


class _Problem:
    """Parameter vector θ = (ln k_0 … ln k_{P−1}, ln c1, origin, [ln f_free]) ↔ probe/contact;
    variable-projection residual and its Kaufman Jacobian −P⊥ (∂A/∂θ) c.

    With a :class:`_Valley`, the refinement works in offsets from it: internal (ln k…, ln c1 −
    C(x̄), origin − O(x̄), ln f_free − F(x̄)) with x̄ the mean ln k, so it crosses the valley instead
    of crawling along it. The spot-averaged state basis (:func:`~nullspot.instrument.detection.spot_basis`)
    depends on the probe and the origin only: it is kept for the last few (f_free, origin), so steps
    in k* and c1 cost one batched 2×2 solve over (tune, frequency)."""

    _SPOT_CACHE = 4

    def __init__(self, probe, template, model, detection, spot_um, names, pos, f, h, sigma, valley=None):
        self.valley = valley
        self.probe, self.template, self.model = probe, template, model
        self.detection, self.spot_um, self.names = detection, spot_um, names
        self.pos, self.f, self.h = pos, f, h
        self.n_pos = pos.size
        self.n_k = sum(1 for n in names if n.startswith("ln_k_"))  # 1 (one contact) or one per tune (drift)
        self._tail = [names.index(n) for n in ("ln_f_free", "ln_c1", "origin_um")] if valley is not None else []
        sigma = np.asarray(sigma, float)  # per tune (P,) or per point (P, F)
        self.wrow = (1.0 / np.broadcast_to(sigma.reshape(pos.size, -1), (pos.size, f.size))).ravel()
        self.y = h.ravel() * self.wrow
        self._cache: tuple | None = None
        self._spots: dict[tuple, np.ndarray] = {}

    def _shift(self, theta, sign):
        t = np.array(theta, float)
        if self.valley is not None:
            t[self._tail] += sign * self.valley(float(np.mean(t[:self.n_k])))
        return t

    def physical(self, theta):
        """Internal θ → physical (ln k…, ln c1, origin, [ln f_free])."""
        return self._shift(theta, 1.0)

    def internal(self, theta_phys):
        """Physical θ → internal (the valley depends on the ln k, which the map keeps)."""
        return self._shift(theta_phys, -1.0)

    def to_physical_matrix(self, theta):
        """∂θ_phys/∂θ_internal (the valley's slopes in the ln k columns)."""
        t = np.eye(len(self.names))
        if self.valley is not None:
            t[np.ix_(self._tail, range(self.n_k))] += self.valley(float(np.mean(theta[:self.n_k])), 1)[:, None] / self.n_k
        return t

    def build_physical(self, theta_phys):
        d = dict(zip(self.names, theta_phys))
        probe = self.probe
        if "ln_f_free" in d:
            probe = probe.replace(mass=None, free_resonance=math.exp(d["ln_f_free"]))
        k = np.exp(np.asarray(theta_phys[:self.n_k], float))
        contact = self.template.replace(normal_stiffness=float(np.exp(np.mean(np.log(k)))),
                                        normal_damping=math.exp(d["ln_c1"]))
        return probe, contact, d["origin_um"], (None if self.n_k == 1 else k)

    def build(self, theta):
        return self.build_physical(self.physical(theta))

    def _spot(self, probe, contact, origin):
        key = (probe.free_resonance_hz, float(origin))
        hit = self._spots.get(key)
        if hit is None:
            x = lever_position_m(probe.length, origin, self.pos)
            hit = spot_basis(probe, contact, self.model, self.detection, self.spot_um, self.f, x)
            if len(self._spots) >= self._SPOT_CACHE:
                self._spots.pop(next(iter(self._spots)))
            self._spots[key] = hit
        return hit

    def design(self, zp, ze):
        """The linear columns (a, a·r, s0): the model a·(Z_p + r Z_e) + s0; rows position-major.
        Further linear nuisance terms (e.g. a per-tune background) are columns added here."""
        return np.stack([zp.ravel(), ze.ravel(), np.ones(zp.size, complex)], axis=1)

    @property
    def n_linear(self) -> int:
        """Number of complex linear coefficients eliminated by the projection."""
        return self.design(np.zeros((1, 1), complex), np.zeros((1, 1), complex)).shape[1]

    def columns_physical(self, theta_phys):
        """Weighted design matrix at a physical parameter vector."""
        probe, contact, origin, k = self.build_physical(theta_phys)
        with np.errstate(invalid="ignore", divide="ignore"):  # a spot off the lever → NaN → the residual's wall
            zp, ze = _basis(probe, contact, self.model, self.detection, self.spot_um, origin, self.pos, self.f, k,
                            spot=self._spot(probe, contact, origin))
        return self.design(zp, ze) * self.wrow[:, None]

    def columns(self, theta):
        return self.columns_physical(self.physical(theta))

    def solve(self, theta):
        key = np.asarray(theta, float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        a = self.columns(theta)
        scale = np.linalg.norm(a, axis=0)
        scale[scale == 0] = 1.0
        q, r = np.linalg.qr(a / scale)
        coef = np.linalg.solve(r, q.conj().T @ self.y) / scale
        out = (a, q, coef, self.y - a @ coef)
        self._cache = (key, out)
        return out

    def project(self, theta):
        _, _, coef, res = self.solve(theta)
        return coef, res

    def residual(self, theta):
        try:
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                res = self.solve(theta)[3]
        except (NullspotError, np.linalg.LinAlgError, FloatingPointError, OverflowError, ValueError):
            return np.full(2 * self.h.size, 1e6)
        if not np.all(np.isfinite(res)):  # e.g. the spot left the lever: a wall, not a NaN
            return np.full(2 * self.h.size, 1e6)
        return np.concatenate([res.real, res.imag])

    def jacobian(self, theta):
        """Forward differences: an internal offset (c1, origin, f_free) moves its physical parameter
        alone; an ln k_p moves its own tune's rows directly and, through the mean ln k, the valley
        (all rows) — two evaluations for all ln k together."""
        theta = np.asarray(theta, float)
        a, q, coef, _ = self.solve(theta)
        tp = self.physical(theta)
        m0 = a @ coef
        h = 1e-6

        def moved(dt):
            return (self.columns_physical(tp + dt) @ coef - m0) / h

        cols = []
        n_k = self.n_k
        # all ln k together (the valley included): one evaluation, exact along the valley, where the
        # model barely changes and a sum of separate columns would cancel
        together = (self.columns(theta + h * np.r_[np.ones(n_k), np.zeros(theta.size - n_k)]) @ coef - m0) / h
        if n_k == 1:
            cols.append(together)
        else:  # every ln k_p moves its own rows directly; their mean moves the valley (all rows)
            dk = moved(np.r_[np.full(n_k, h), np.zeros(theta.size - n_k)])
            dv = (together - dk) / n_k
            rows = np.repeat(np.arange(self.n_pos), self.f.size)
            cols += [np.where(rows == p, dk, 0.0) + dv for p in range(n_k)]
        for j in range(n_k, theta.size):
            hj = h * max(1.0, abs(tp[j]))
            cols.append(moved(hj * np.eye(theta.size)[j]) * (h / hj))
        d = np.stack(cols, axis=1)
        jc = -(d - q @ (q.conj().T @ d))
        return np.concatenate([jc.real, jc.imag])


def _lab(name: str, v: float) -> str:
    """A bound in lab units for messages."""
    if name == "origin_um":
        return f"{v:.1f} µm"
    if name == "ln_f_free":
        return f"{math.exp(v) / 1e3:.1f} kHz"
    return f"{math.exp(v):.3g}"


def _stage(x_over_l: float, probe: Probe, origin_um: float) -> float:
    return float(stage_position_um(probe.length, origin_um, x_over_l * probe.length))


def _measured_null(branches, pos) -> float | None:
    """Stage position of the measured null: the crossing of the antiresonance and resonance branches
    (paper Fig. 2a), extrapolated linearly when the sweep does not reach it; None without branches."""
    from ..experiment.roots import first_zero

    fa = branches["antiresonance_hz"].values
    fr = branches["model_hz"].values
    ok = np.isfinite(fa) & np.isfinite(fr)
    if ok.sum() < 2:
        return None
    g = fa[ok] - fr[ok]
    p = pos[ok]
    p_ns = first_zero(p, g)
    if p_ns is None:  # extrapolate the (linear) branch difference
        slope, icpt = np.polyfit(p, g, 1)
        p_ns = -icpt / slope if slope != 0 else None
    return None if p_ns is None else float(p_ns)


def fit_sweep(spec: xr.Dataset, probe: Probe, *, calibrated: bool = False, model: str = "m4",
              detection: str = "displacement", spot_diameter_um: float = 4.0, k2_ratio: float = 1.0,
              tip_model: str = "cone-full", cone_lateral_stiffness: float | None = None,
              window_line_widths: float = 5.0, chi2_max: float = CHI2_MAX,
              quasistatic_hz: float = 30e3) -> SweepFit:
    """Fit ``spec`` (a :func:`nullspot.experiment.spectrogram`) and predict the four operating points.

    ``calibrated``: the probe's mass/free resonance are known (a calibrated probe file) and stay
    fixed; otherwise ln f_free is fitted. Input that cannot be fitted → :class:`FitError`; a fit
    that does not describe the data returns ``ok=False`` with its ``reasons``.
    """
    from scipy.optimize import least_squares

    from ..experiment.branches import fit_branches
    from ..experiment.errors import AnalysisError
    from ..experiment.noise import tune_noise
    from ..resonance import resonances
    from ..solver import BeamModel
    from ..nulls import operating_points
    from .calibrate import estimate_contact

    if detection not in DETECTIONS:
        raise ParameterError(f"detection must be one of {', '.join(DETECTIONS)}, got {detection!r}")
    n_pos = spec.sizes.get("position", 0)
    if "response" not in spec or n_pos < 3:
        raise FitError(f"fit-sweep needs tunes at ≥ 3 positions, got {n_pos}")
    pos = spec["position"].values.astype(float)
    if np.unique(pos).size != pos.size:
        raise FitError("positions repeat: each tune needs its own laser position")
    f_all = spec["frequency"].values.astype(float)
    h_all = spec["response"].values.astype(complex)
    if not np.all(np.isfinite(h_all)):
        raise FitError("the spectrogram has non-finite samples")
    try:
        br = fit_branches(spec)
    except AnalysisError as exc:
        raise FitError(str(exc)) from None
    valid = br["resonance_valid"].values.astype(bool)
    if not valid.any():
        raise FitError("no tune shows a resonance above the noise: nothing to fit")
    f_meas = br["resonance_hz"].values
    q_meas = br["q_factor"].values
    f0 = float(np.median(f_meas[valid]))
    q0 = float(np.median(q_meas[valid]))
    conj = "rises" in br.attrs.get("phase_convention", "")
    width = f0 / q0
    df = float(np.median(np.diff(f_all)))
    if df > width / 5:
        raise FitError(f"the tunes' frequency step {df:.4g} Hz is coarser than 1/5 of the line width "
                       f"{width:.4g} Hz: the resonance cannot be resolved")
    band = (f0 - window_line_widths * width, f0 + window_line_widths * width)
    sel = (f_all >= band[0]) & (f_all <= band[1])
    if sel.sum() < 20:
        raise FitError(f"only {int(sel.sum())} frequencies within ±{window_line_widths:g} line widths of the "
                       f"resonance at {f0 / 1e3:.3f} kHz: widen the tune window")
    f = f_all[sel]
    h = h_all[:, sel]
    if conj:
        h = np.conj(h)
    noise = tune_noise(f_all, h_all, band)
    sigma = noise.sigma()  # (position, frequency in the band)
    if not np.all(noise.floor > 0):
        raise FitError("the noise of some tune is zero: the data look synthetic without noise")

    # start values from the data
    cone = {} if cone_lateral_stiffness is None else {"cone_lateral_stiffness": cone_lateral_stiffness}
    template = Contact(normal_stiffness=1e3, lateral_ratio=k2_ratio, tip_model=tip_model, **cone)
    L_um = probe.length * 1e6
    # the spot centre may sit up to a spot radius beyond the free end (its near half still reflects)
    o_lo, o_hi = float(pos.max()) - 0.5 * spot_diameter_um, L_um + float(pos.min()) - 1e-3
    if o_lo >= o_hi:
        raise FitError(f"the positions span {pos.max() - pos.min():.1f} µm, more than the lever length {L_um:.0f} µm")
    f_pos = br["model_hz"].values.astype(float)
    f_pos = np.where(np.isfinite(f_pos), f_pos, f0)
    n_pos = pos.size
    # a contact drifting along the sweep (the shared pole's drift significant, DRIFT_Z) gets one k* per
    # tune; otherwise one k* for the sweep
    slope, slope_se = br.attrs.get("f_cr_drift_hz_per_um", math.nan), br.attrs.get("f_cr_drift_se_hz_per_um", math.nan)
    if math.isfinite(slope) and math.isfinite(slope_se) and slope_se > 0:
        drift = abs(slope) > DRIFT_Z * slope_se
    else:
        fv, sv = f_meas[valid], br["resonance_hz_se"].values[valid]
        spread = float(np.sum((fv - np.average(fv, weights=sv**-2)) ** 2 / sv**2) / max(fv.size - 1, 1)) if fv.size > 1 else 0.0
        drift = spread > DRIFT_CHI2
    n_k = n_pos if drift else 1
    names = [f"ln_k_{i}" for i in range(n_k)] + ["ln_c1", "origin_um"] + ([] if calibrated else ["ln_f_free"])
    ff0 = probe.free_resonance_hz
    lo = {"ln_c1": math.log(C1_BOUNDS[0]), "origin_um": o_lo, "ln_f_free": math.log(ff0 / 3)}
    hi = {"ln_c1": math.log(C1_BOUNDS[1]), "origin_um": o_hi, "ln_f_free": math.log(ff0 * 3)}
    for i in range(n_k):
        lo[f"ln_k_{i}"], hi[f"ln_k_{i}"] = math.log(1.0), math.log(1e7)
    unreachable = FitError(f"the measured resonance {f0 / 1e3:.3f} kHz (Q {q0:.0f}) cannot be reached with this probe "
                           f"(free resonance {ff0 / 1e3:.3g} kHz{'' if calibrated else ' ±20 %'}) for any contact "
                           "stiffness: check the probe file")
    p_ns = _measured_null(br, pos)
    origin_default = 35.0 + float(pos.min())
    # candidates (physical θ) along the family that puts the model resonance on the measured peak
    # with its Q and the model null on the measured one (antiresonance crossing): f_free is free
    # (±20 % around the probe's value, the Multi75E-G tolerance) unless calibrated
    candidates: list[np.ndarray] = []
    if calibrated:
        valley = None
        est = estimate_contact(probe, f0, q0, template, model, f_each_hz=f_pos)
        if est is None:
            raise unreachable
        k1, c1, k_each = est
        ops = operating_points(probe, template.replace(normal_stiffness=k1, normal_damping=c1), model,
                               quasistatic_hz=quasistatic_hz)
        null = ops.d_ns if detection == "displacement" else ops.s_ns
        origin0 = origin_default if p_ns is None or null.kind == "none" else p_ns + null.from_end_um
        candidates.append(np.r_[np.log(k_each) if drift else [math.log(k1)], math.log(c1), origin0])
    else:
        valley = _valley(probe, template, model, detection, f0, q0, p_ns, origin_default, (ff0 / 3, ff0 * 3),
                         quasistatic_hz)
        if valley is None:
            raise unreachable
        for ln_ff in np.log(ff0 * np.geomspace(0.8, 1.25, 9)):
            x = valley.x_of_ln_ff(ln_ff)
            if x is None:
                continue
            _, ln_c1, origin0 = valley(x)
            ln_k = np.full(n_k, x)
            if drift:  # each tune's k* puts the model resonance on that tune's peak at this f_free
                xs = [valley.x_of_ln_ff(ln_ff + math.log(f0 / fp)) for fp in f_pos]
                ln_k = np.array([x if v is None else v for v in xs])
            candidates.append(np.r_[ln_k, ln_c1, origin0, ln_ff])
    if not candidates:
        raise unreachable
    sub = np.unique(np.linspace(0, n_pos - 1, min(n_pos, 8)).round().astype(int))
    n_ks = sub.size if drift else 1
    sub_names = [f"ln_k_{i}" for i in range(n_ks)] + names[n_k:]
    pr_sub = _Problem(probe, template, model, detection, spot_diameter_um, sub_names, pos[sub], f, h[sub], sigma[sub],
                      valley)
    i_o = names.index("origin_um") - n_k

    def scored(c, do):  # (cost on the subset, internal θ) of candidate c with its origin moved by do
        t = np.r_[c[:n_k][sub] if drift else c[:1], c[n_k:]]
        t[n_ks + i_o] = min(max(c[n_k + i_o] + do, o_lo + 0.5), o_hi - 0.5)
        t = pr_sub.internal(t)
        return float(np.sum(pr_sub.residual(t) ** 2)), t

    # every candidate at its valley origin, then the two best also with the origin moved (the
    # measured null may be off by a few µm)
    ranked = sorted((scored(c, 0.0) + (c,) for c in candidates), key=lambda r: r[0])
    starts = [r[:2] for r in ranked]
    starts += [scored(c, do) for *_, c in ranked[:2] for do in (-6.0, -2.0, 2.0, 6.0)]
    # The best few starts are each refined on the subset and the lowest cost wins, then refined on the
    # whole sweep: the candidates sit ~6 % apart in f_free, so the basin of the truth is often the
    # second or third best start, not the first (a 30-tune sweep at 1 µm steps went to k* 625 N/m
    # against a true 1397 with χ²ᵣ 1.43). Levenberg–Marquardt crosses the valley far better than a
    # trust region with bounds; the bounds are checked on the result ("sits on its bound").
    whole = sub.size == n_pos  # the subset is the sweep: the winner's refinement is the fit
    best = min((least_squares(pr_sub.residual, t0, jac=pr_sub.jacobian, method="lm", x_scale="jac",
                              xtol=1e-6, ftol=1e-8, max_nfev=20)
                for _, t0 in sorted(starts, key=lambda c: c[0])[:N_REFINED_STARTS]), key=lambda r: r.cost)
    t = pr_sub.physical(best.x)
    theta0 = np.r_[np.interp(pos, pos[sub], t[:n_ks]), t[n_ks:]] if drift else t
    pr = pr_sub if whole else _Problem(probe, template, model, detection, spot_diameter_um, names, pos, f, h,
                                       sigma, valley)
    bounds = (np.array([lo[n] for n in names]), np.array([hi[n] for n in names]))
    sol = least_squares(pr.residual, pr.internal(theta0), jac=pr.jacobian, method="lm", x_scale="jac",
                        xtol=1e-10, ftol=1e-12, gtol=1e-10, max_nfev=150)
    theta = sol.x
    theta_phys = pr.physical(theta)
    dof = max(sol.fun.size - len(names) - 2 * pr.n_linear, 1)
    chi2 = float(np.sum(sol.fun**2) / dof)
    jac = sol.jac  # least_squares evaluates the Jacobian at its solution
    try:
        cov = np.linalg.inv(jac.T @ jac) * max(chi2, 1.0)
    except np.linalg.LinAlgError:
        raise FitError("the fit is degenerate: its parameters are not identifiable from this sweep") from None
    tmat = pr.to_physical_matrix(theta)  # covariance of the physical parameters
    cov_phys = tmat @ cov @ tmat.T
    coef, _ = pr.project(theta)
    gain, ratio, offset = complex(coef[0]), complex(coef[1] / coef[0]), complex(coef[2])
    probe_fit, contact_fit, origin, k_fit = pr.build_physical(theta_phys)
    if k_fit is None:
        k_fit = np.full(n_pos, contact_fit.normal_stiffness)
    # the model's resonance at each tune (its own k*) and at the mean k*: one batched search
    k_all = np.r_[k_fit, contact_fit.normal_stiffness]
    rs = resonances(BeamModel(probe_fit, contact_fit, model, normal_stiffness=k_all,
                              lateral_stiffness=k_all * contact_fit.k2 / contact_fit.normal_stiffness))
    res = rs[-1]
    f_model = np.array([r.frequency for r in rs[:-1]])

    reasons: list[str] = []
    labels = {"ln_c1": "c1", "origin_um": "stage origin", "ln_f_free": "f_free"}
    labels.update({f"ln_k_{i}": f"k* at {pos[i]:g} µm" if drift else "k*" for i in range(n_k)})
    for j, n in enumerate(names):
        span = bounds[1][j] - bounds[0][j]
        if min(theta_phys[j] - bounds[0][j], bounds[1][j] - theta_phys[j]) < 1e-4 * span:
            reasons.append(f"{labels[n]} sits on (or beyond) its bound "
                           f"[{_lab(n, bounds[0][j])}, {_lab(n, bounds[1][j])}]")
    for k in np.flatnonzero(valid):
        w = f_meas[k] / q_meas[k]
        if not math.isfinite(f_model[k]):
            reasons.append(f"the model has no resonance peak (overdamped) where {pos[k]:g} µm shows one at "
                           f"{f_meas[k] / 1e3:.3f} kHz")
        elif abs(f_model[k] - f_meas[k]) > w:
            reasons.append(f"model resonance {f_model[k] / 1e3:.3f} kHz is {abs(f_model[k] - f_meas[k]) / 1e3:.2f} "
                           f"kHz from the measured {f_meas[k] / 1e3:.3f} kHz at {pos[k]:g} µm, more than one line "
                           f"width ({w / 1e3:.2f} kHz)")
    if not chi2 <= chi2_max:
        reasons.append(f"χ²ᵣ = {chi2:.3g} above the threshold {chi2_max:g}: the model does not describe the "
                       "data within the measured noise")
    if not sol.success:
        reasons.append(f"the least-squares refinement did not converge ({sol.message})")
    errors = dict(zip(names, np.sqrt(np.maximum(np.diag(cov_phys), 0.0)).tolist()))

    fit = SweepFit(ok=not reasons, reasons=reasons, names=names, values=dict(zip(names, theta_phys.tolist())),
                   errors=errors, bounds={n: (lo[n], hi[n]) for n in names}, covariance=cov_phys, gain=gain,
                   drive_ratio=ratio, offset=offset, chi2_reduced=chi2, dof=int(dof), noise_sigma=noise.floor,
                   noise_relative=noise.relative,
                   f_cr_hz=res.frequency, q=res.q_factor,
                   measured={"resonance_hz": f_meas, "q": q_meas, "valid": valid, "position_um": pos,
                             "model_resonance_hz": f_model},
                   window_hz=(float(f[0]), float(f[-1])), conjugate=conj, probe=probe_fit, contact=contact_fit,
                   model=model, detection=detection, spot_diameter_um=spot_diameter_um)
    fit.points = _predict(pr, theta_phys, cov_phys, quasistatic_hz)
    return fit


def _predict(pr: _Problem, theta_phys, cov_phys, quasistatic_hz) -> dict[str, dict]:
    """Operating points in the stage coordinate with delta-method 95 % intervals (central differences
    in the physical parameters, steps of 0.2 standard errors).

    The points depend on the per-tune stiffnesses only through their mean ln k* (one direction for
    all), and on the origin by a pure shift (∂/∂origin = 1); the ln k* and ln c1 steps share the
    fitted probe and are one batched search, ln f_free takes one search per step."""
    from ..nulls import operating_points_batch
    from ..solver import BeamModel

    names, n = pr.names, pr.n_k
    probe, contact, origin, _ = pr.build_physical(theta_phys)
    i_c, i_o = names.index("ln_c1"), names.index("origin_um")
    u_k = np.r_[np.full(n, 1.0 / n), np.zeros(len(names) - n)]  # the mean ln k*
    steps = [max(1e-6, 0.2 * math.sqrt(max(float(u_k @ cov_phys @ u_k), 0.0))),
             max(1e-6, 0.2 * math.sqrt(max(cov_phys[i_c, i_c], 0.0)))]
    ln_k, ln_c = math.log(contact.normal_stiffness), math.log(contact.normal_damping)
    ks = np.exp(ln_k + steps[0] * np.array([0.0, 1.0, -1.0, 0.0, 0.0]))
    cs = np.exp(ln_c + steps[1] * np.array([0.0, 0.0, 0.0, 1.0, -1.0]))
    ratio = contact.k2 / contact.normal_stiffness
    ops = operating_points_batch(BeamModel(probe, contact, pr.model, normal_stiffness=ks, lateral_stiffness=ratio * ks,
                                           normal_damping=cs), quasistatic_hz=quasistatic_hz)

    def stage(o, p=probe):
        return {name: (_stage(getattr(o, name).x_over_l, p, origin) if getattr(o, name).kind != "none" else math.nan)
                for name in POINTS}

    vals = [stage(o) for o in ops]
    grads = {name: np.zeros(len(names)) for name in POINTS}
    for name in POINTS:
        grads[name][:n] = (vals[1][name] - vals[2][name]) / (2 * steps[0]) / n
        grads[name][i_c] = (vals[3][name] - vals[4][name]) / (2 * steps[1])
        grads[name][i_o] = 1.0
    if "ln_f_free" in names:
        i_f = names.index("ln_f_free")
        hf = max(1e-6, 0.2 * math.sqrt(max(cov_phys[i_f, i_f], 0.0)))
        ends = []
        for sgn in (1.0, -1.0):
            p = probe.replace(mass=None, free_resonance=probe.free_resonance_hz * math.exp(sgn * hf))
            ends.append(stage(operating_points_batch(BeamModel(p, contact, pr.model), quasistatic_hz=quasistatic_hz)[0], p))
        for name in POINTS:
            grads[name][i_f] = (ends[0][name] - ends[1][name]) / (2 * hf)
    out = {}
    for name in POINTS:
        v, kind = vals[0][name], getattr(ops[0], name).kind
        g = grads[name]
        se = float(math.sqrt(max(g @ cov_phys @ g, 0.0))) if np.all(np.isfinite(g)) and math.isfinite(v) else math.nan
        out[name] = {"value": v, "se": se, "kind": kind,
                     "ci": None if not math.isfinite(se) else [v - Z95 * se, v + Z95 * se]}
    return out


def plot_fit(fit: SweepFit, spectrogram: xr.Dataset, path) -> None:
    """Model over data: amplitude and phase at every position (offset per position) around the
    resonance, and the spectrogram with the model resonance and the predicted operating points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import write_with

    pos = spectrogram["position"].values.astype(float)
    f = spectrogram["frequency"].values.astype(float)
    win = (f >= fit.window_hz[0]) & (f <= fit.window_hz[1])
    fw = f[win]
    data = spectrogram["response"].values[:, win]
    fine = np.linspace(fw[0], fw[-1], 400)
    model = fit.response(pos, fine)
    fig, ax = plt.subplots(1, 3, figsize=(15, 6), constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    top = np.nanmax(np.abs(data))
    for k, p in enumerate(pos):
        col = cmap(k / max(pos.size - 1, 1))
        off = k * top * 0.15
        ax[0].plot(fw / 1e3, np.abs(data[k]) + off, ".", ms=2, color=col)
        ax[0].plot(fine / 1e3, np.abs(model[k]) + off, "-", lw=0.8, color=col)
        ph_d = np.degrees(np.unwrap(np.angle(data[k])))
        ph_m = np.degrees(np.unwrap(np.angle(model[k])))
        ph_m += 360.0 * np.round((ph_d[0] - ph_m[0]) / 360.0)
        ax[1].plot(fw / 1e3, ph_d + 40 * k, ".", ms=2, color=col)
        ax[1].plot(fine / 1e3, ph_m + 40 * k, "-", lw=0.8, color=col)
    units = spectrogram["amplitude"].attrs.get("units", "")
    ax[0].set(xlabel="frequency (kHz)", ylabel=f"amplitude ({units}), offset per position",
              title="amplitude: data (dots), model (lines)")
    ax[1].set(xlabel="frequency (kHz)", ylabel="phase (deg), +40° per position", title="phase")
    amp = np.abs(spectrogram["response"].values)
    ax[2].pcolormesh(f / 1e3, pos, np.log10(np.maximum(amp, 1e-300)), shading="nearest", cmap="magma")
    ax[2].axvline(fit.f_cr_hz / 1e3, color="c", lw=1, label=f"model f_CR {fit.f_cr_hz / 1e3:.2f} kHz")
    mk = {"d_ns": ("w", "-"), "d_esbs": ("lime", "--"), "s_ns": ("w", ":"), "s_esbs": ("lime", ":")}
    for n, (c, ls) in mk.items():
        pt = fit.points.get(n, {})
        v = pt.get("value")
        if v is not None and math.isfinite(v) and pos.min() - 20 <= v <= pos.max() + 20:
            ax[2].axhline(v, color=c, ls=ls, lw=1, label=f"{n.upper().replace('_', '-')} {v:.2f} µm ({pt.get('kind')})")
            if pt.get("ci"):
                ax[2].axhspan(*pt["ci"], color=c, alpha=0.15)
    ax[2].set(xlabel="frequency (kHz)", ylabel="stage position (µm)",
              title=f"log10 |H|; χ²ᵣ = {fit.chi2_reduced:.2f}" + ("" if fit.ok else " — FIT FAILED"))
    ax[2].legend(fontsize=7, loc="lower right")
    try:
        write_with(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), option="--png")
    finally:
        plt.close(fig)
