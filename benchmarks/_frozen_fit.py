"""Frozen copy of fit-sweep's fit before issue #10's speed work, for benchmarks only.

benchmarks/bench_fit.py runs it in the same process as nullspot.instrument.fit and prints the ratio.
It is nullspot/instrument/fit.py as of main 60961cb with absolute imports; do not edit it (it is
the baseline, not a second implementation). load_sweep and plot_fit are left out, and what the
speed work left unchanged (SweepFit, FitError, constants, label helpers) is imported; ``_detect`` is
nullspot/instrument/detection.py's ``detect`` of the same commit (one solve per centre when k* varies).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from nullspot.contact import Contact
from nullspot.drive import Drive
from nullspot.errors import NullspotError, ParameterError
from nullspot.probe import Probe
from nullspot.instrument.detection import DETECTIONS, detect
from nullspot.instrument.stage import lever_position_m, stage_position_um

__all__ = ["fit_sweep"]

# unchanged by the speed work: shared with the current module
from nullspot.instrument.fit import CHI2_MAX, DRIFT_CHI2, POINTS, Z95, FitError, SweepFit, _lab, _stage  # noqa: E402,F401


_DRIVES = {"p": Drive(sample_normal=1e-12), "e": Drive.body_electrostatic(1.0, 1.0)}


def _detect(probe, contact, model, detection, spot_um, f, xc, drives, normal_stiffness=None):
    if normal_stiffness is None:
        return detect(probe, contact, model, detection, spot_um, f, xc, drives)
    k1 = np.asarray(normal_stiffness, float)
    ratio = contact.k2 / contact.normal_stiffness if contact.normal_stiffness > 0 else 0.0
    out = {name: np.empty((f.size, xc.size), complex) for name in drives}
    for i, k in enumerate(k1):
        c = contact.replace(normal_stiffness=float(k), lateral_stiffness=float(ratio * k), lateral_ratio=None)
        d = detect(probe, c, model, detection, spot_um, f, xc[i:i + 1], drives)
        for name in drives:
            out[name][:, i] = d[name][:, 0]
    return out


def _basis(probe, contact, model, detection, spot_um, origin_um, pos_um, f, k_per_position=None):
    """(Z_piezo, Z_es), each (position, frequency); ``k_per_position``: k* at each tune."""
    x = lever_position_m(probe.length, origin_um, pos_um)
    d = _detect(probe, contact, model, detection, spot_um, f, x, _DRIVES, normal_stiffness=k_per_position)
    return d["p"].T, d["e"].T


class _Problem:
    """Parameter vector θ = (ln k_0 … ln k_{P−1}, ln c1, origin, [ln f_free]) ↔ probe/contact;
    variable-projection residual and its Kaufman Jacobian −P⊥ (∂A/∂θ) c."""

    def __init__(self, probe, template, model, detection, spot_um, names, pos, f, h, sigma, valley=None):
        self.valley = valley  # (ln f_free, ln k*, origin) along the family that keeps the measured f_CR, D-NS
        self.probe, self.template, self.model = probe, template, model
        self.detection, self.spot_um, self.names = detection, spot_um, names
        self.pos, self.f, self.h = pos, f, h
        self.n_pos = pos.size
        self.n_k = sum(1 for n in names if n.startswith("ln_k_"))  # 1 (one contact) or one per tune (drift)
        sigma = np.asarray(sigma, float)  # per tune (P,) or per point (P, F)
        self.wrow = (1.0 / np.broadcast_to(sigma.reshape(pos.size, -1), (pos.size, f.size))).ravel()
        self.y = h.ravel() * self.wrow
        self._cache: tuple | None = None

    def _offsets(self, ln_ff):
        if self.valley is None:
            return 0.0, 0.0
        ck, co = self.valley  # smooth (polynomial) curves: the Jacobian must not see kinks
        return float(np.polyval(ck, ln_ff)), float(np.polyval(co, ln_ff))

    def physical(self, theta):
        """θ → (ln k…, ln c1, origin, [ln f_free]): internally ln k and the origin are offsets from the
        valley (the f_free family that keeps the measured resonance and null), which the fit then
        crosses instead of crawling along."""
        t = np.array(theta, float)
        if self.valley is not None:
            dk, do = self._offsets(t[-1])
            t[:self.n_k] += dk
            t[self.names.index("origin_um")] += do
        return t

    def internal(self, theta_phys):
        t = np.array(theta_phys, float)
        if self.valley is not None:
            dk, do = self._offsets(t[-1])
            t[:self.n_k] -= dk
            t[self.names.index("origin_um")] -= do
        return t

    def build(self, theta):
        theta = self.physical(theta)
        d = dict(zip(self.names, theta))
        probe = self.probe
        if "ln_f_free" in d:
            probe = probe.replace(mass=None, free_resonance=math.exp(d["ln_f_free"]))
        k = np.exp(np.asarray(theta[:self.n_k], float))
        contact = self.template.replace(normal_stiffness=float(np.exp(np.mean(np.log(k)))),
                                        normal_damping=math.exp(d["ln_c1"]))
        return probe, contact, d["origin_um"], (None if self.n_k == 1 else k)

    def columns(self, theta):
        """Weighted design matrix (rows position-major) of the linear coefficients (a, a·r, s0)."""
        probe, contact, origin, k = self.build(theta)
        with np.errstate(invalid="ignore", divide="ignore"):  # a spot off the lever → NaN → the residual's wall
            zp, ze = _basis(probe, contact, self.model, self.detection, self.spot_um, origin, self.pos, self.f, k)
        a = np.stack([zp.ravel(), ze.ravel(), np.ones(zp.size, complex)], axis=1)
        return a * self.wrow[:, None]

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
        theta = np.asarray(theta, float)
        a, q, coef, _ = self.solve(theta)
        m0 = a @ coef
        cols = []
        h = 1e-6
        first = 0
        if self.n_k > 1:  # every ln k_p moves its own rows only: one evaluation for all of them
            t = theta.copy()
            t[:self.n_k] += h
            dk = (self.columns(t) @ coef - m0) / h
            rows = np.repeat(np.arange(self.n_pos), self.f.size)
            for p in range(self.n_pos):
                cols.append(np.where(rows == p, dk, 0.0))
            first = self.n_k
        for j in range(first, theta.size):
            t = theta.copy()
            hj = h * max(1.0, abs(theta[j]))
            t[j] += hj
            cols.append((self.columns(t) @ coef - m0) / hj)
        d = np.stack(cols, axis=1)
        jc = -(d - q @ (q.conj().T @ d))
        return np.concatenate([jc.real, jc.imag])


def _points(pr: _Problem, theta, quasistatic_hz):
    from nullspot.nulls import operating_points

    probe, contact, origin, _ = pr.build(theta)
    ops = operating_points(probe, contact, pr.model, quasistatic_hz=quasistatic_hz)
    out = {}
    for n in POINTS:
        pt = getattr(ops, n)
        out[n] = (_stage(pt.x_over_l, probe, origin) if pt.kind != "none" else math.nan, pt.kind)
    return out, ops


def _start_origin(branches, null, pos, default):
    """Stage origin that puts the model's null (a :class:`nullspot.nulls.NullPoint`) on the measured
    crossing of the antiresonance and resonance branches (the measured null, paper Fig. 2a)."""
    from nullspot.experiment.roots import first_zero

    fa = branches["antiresonance_hz"].values
    fr = branches["model_hz"].values
    ok = np.isfinite(fa) & np.isfinite(fr)
    if null.kind == "none" or ok.sum() < 2:
        return default
    g = fa[ok] - fr[ok]
    p = pos[ok]
    p_ns = first_zero(p, g)
    if p_ns is None:  # extrapolate the (linear) branch difference
        slope, icpt = np.polyfit(p, g, 1)
        p_ns = -icpt / slope if slope != 0 else default
    return float(p_ns + null.from_end_um)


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

    from nullspot.experiment.branches import fit_branches
    from nullspot.experiment.errors import AnalysisError
    from nullspot.experiment.noise import tune_noise
    from nullspot.resonance import resonances
    from nullspot.solver import BeamModel
    from nullspot.nulls import operating_points
    from nullspot.instrument.calibrate import estimate_contact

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
    # a contact drifting along the sweep (per-tune peaks differing by more than their errors) gets one
    # k* per tune; otherwise one k* for the sweep
    fv, sv = f_meas[valid], br["resonance_hz_se"].values[valid]
    spread = float(np.sum((fv - np.average(fv, weights=sv**-2)) ** 2 / sv**2) / max(fv.size - 1, 1)) if fv.size > 1 else 0.0
    drift = spread > DRIFT_CHI2
    n_k = n_pos if drift else 1
    names = [f"ln_k_{i}" for i in range(n_k)] + ["ln_c1", "origin_um"] + ([] if calibrated else ["ln_f_free"])
    ff0 = probe.free_resonance_hz
    lo = {"ln_c1": math.log(1e-9), "origin_um": o_lo, "ln_f_free": math.log(ff0 / 3)}
    hi = {"ln_c1": math.log(1e-1), "origin_um": o_hi, "ln_f_free": math.log(ff0 * 3)}
    for i in range(n_k):
        lo[f"ln_k_{i}"], hi[f"ln_k_{i}"] = math.log(1.0), math.log(1e7)
    # candidates along the family that puts the model resonance on the measured peak: f_free is
    # free (±20 % around the probe's value, the Multi75E-G tolerance), k*, c1 follow from (f_CR, Q)
    # and the stage origin from the measured D-NS (antiresonance crossing); the best one starts
    # the refinement
    grid = [ff0] if calibrated else list(ff0 * np.geomspace(0.8, 1.25, 9))
    sub = np.unique(np.linspace(0, n_pos - 1, min(n_pos, 8)).round().astype(int))
    n_ks = sub.size if drift else 1
    sub_names = [f"ln_k_{i}" for i in range(n_ks)] + names[n_k:]
    pr_sub = _Problem(probe, template, model, detection, spot_diameter_um, sub_names, pos[sub], f, h[sub], sigma[sub])
    starts: list[tuple[float, np.ndarray]] = []
    nodes: list[tuple[float, float, float]] = []
    for ff in grid:
        pr_ff = probe if calibrated else probe.replace(mass=None, free_resonance=ff)
        est = estimate_contact(pr_ff, f0, q0, template, model, f_each_hz=f_pos)
        if est is None:
            continue
        k1, c1, k_each = est
        ops = operating_points(pr_ff, template.replace(normal_stiffness=k1, normal_damping=c1), model,
                               quasistatic_hz=quasistatic_hz)
        origin0 = _start_origin(br, ops.d_ns if detection == "displacement" else ops.s_ns, pos, 35.0 + float(pos.min()))
        vals = {"ln_c1": math.log(c1), "ln_f_free": math.log(ff)}
        best_here = (math.inf, None)
        for do in (-6.0, -2.0, 0.0, 2.0, 6.0):
            vals["origin_um"] = min(max(origin0 + do, o_lo + 0.5), o_hi - 0.5)
            t = np.r_[np.log(k_each[sub]) if drift else [math.log(k1)], [vals[n] for n in names[n_k:]]]
            cost = float(np.sum(pr_sub.residual(t) ** 2))
            if cost < best_here[0]:
                best_here = (cost, t)
        if best_here[1] is not None:
            starts.append(best_here)
            nodes.append((math.log(ff), math.log(k1), origin0))
    if not starts:
        raise FitError(f"the measured resonance {f0 / 1e3:.3f} kHz (Q {q0:.0f}) cannot be reached with this probe "
                       f"(free resonance {ff0 / 1e3:.3g} kHz{'' if calibrated else ' ±20 %'}) for any contact "
                       "stiffness: check the probe file")
    valley = None
    if not calibrated and len(nodes) >= 2:
        x, lk, org = (np.array(v, float) for v in zip(*sorted(nodes)))
        deg = min(2, x.size - 1)
        valley = (np.polyfit(x, lk, deg), np.polyfit(x, org, deg))
    pr_sub.valley = valley
    starts = [(c, pr_sub.internal(t)) for c, t in starts]
    # the family is a long shallow valley: refine the two best starts on the subset, keep the best
    whole = sub.size == n_pos  # the subset is the sweep: its best refinement is the fit
    best = (math.inf, None, None)
    for _, t in sorted(starts, key=lambda c: c[0])[:2]:
        # Levenberg–Marquardt follows the long curved valley of (k*, f_free, origin) far better than
        # a trust region with bounds; the bounds are checked on the result ("sits on its bound")
        r = least_squares(pr_sub.residual, t, jac=pr_sub.jacobian,
                          method="lm", x_scale="jac", xtol=1e-10 if whole else 1e-6,
                          ftol=1e-12 if whole else 1e-8, max_nfev=150 if whole else 20)
        if r.cost < best[0]:
            best = (r.cost, r.x, r)
    t = best[1]
    theta0 = np.r_[np.interp(pos, pos[sub], t[:n_ks]), t[n_ks:]] if drift else t
    pr = _Problem(probe, template, model, detection, spot_diameter_um, names, pos, f, h, sigma, valley)
    bounds = (np.array([lo[n] for n in names]), np.array([hi[n] for n in names]))
    if whole:
        sol = best[2]
    else:
        sol = least_squares(pr.residual, theta0, jac=pr.jacobian, method="lm", x_scale="jac",
                            xtol=1e-10, ftol=1e-12, gtol=1e-10, max_nfev=150)
    theta = sol.x
    theta_phys = pr.physical(theta)
    n_lin = 3
    dof = max(sol.fun.size - len(names) - 2 * n_lin, 1)
    chi2 = float(np.sum(sol.fun**2) / dof)
    jac = pr.jacobian(theta)
    try:
        cov = np.linalg.inv(jac.T @ jac) * max(chi2, 1.0)
    except np.linalg.LinAlgError:
        raise FitError("the fit is degenerate: its parameters are not identifiable from this sweep") from None
    # covariance of the physical parameters: the valley offsets are a smooth map of ln f_free
    tmat = np.eye(theta.size)
    if valley is not None:
        hstep = 1e-6
        tmat[:, -1] = (pr.physical(theta + hstep * np.eye(theta.size)[-1]) - theta_phys) / hstep
    cov_phys = tmat @ cov @ tmat.T
    coef, _ = pr.project(theta)
    gain, ratio, offset = complex(coef[0]), complex(coef[1] / coef[0]), complex(coef[2])
    probe_fit, contact_fit, origin, k_fit = pr.build(theta)
    if k_fit is None:
        k_fit = np.full(n_pos, contact_fit.normal_stiffness)
    res = resonances(BeamModel(probe_fit, contact_fit, model))[0]
    # the model's resonance at each tune (its own k*): batched over the per-tune stiffness
    bm_pos = BeamModel(probe_fit, contact_fit, model, normal_stiffness=k_fit,
                       lateral_stiffness=k_fit * contact_fit.k2 / contact_fit.normal_stiffness)
    f_model = np.array([r.frequency for r in resonances(bm_pos)])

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
                   drive_ratio=ratio, offset=offset, chi2_reduced=chi2, dof=int(dof), noise_sigma=noise.floor, noise_relative=noise.relative,
                   f_cr_hz=res.frequency, q=res.q_factor,
                   measured={"resonance_hz": f_meas, "q": q_meas, "valid": valid, "position_um": pos,
                             "model_resonance_hz": f_model},
                   window_hz=(float(f[0]), float(f[-1])), conjugate=conj, probe=probe_fit, contact=contact_fit,
                   model=model, detection=detection, spot_diameter_um=spot_diameter_um)
    fit.points = _predict(pr, theta, cov, quasistatic_hz)
    return fit


def _predict(pr: _Problem, theta, cov, quasistatic_hz) -> dict[str, dict]:
    """Operating points in the stage coordinate with delta-method 95 % intervals (central differences).

    The points depend on the per-tune stiffnesses only through their mean ln k*: one direction for all."""
    p0, _ = _points(pr, theta, quasistatic_hz)
    n = pr.n_k
    dirs = [np.r_[np.full(n, 1.0), np.zeros(theta.size - n)]]
    dirs += [np.eye(theta.size)[j] for j in range(n, theta.size)]
    grads = {name: np.zeros(theta.size) for name in POINTS}
    for k, u in enumerate(dirs):
        var = float(u @ cov @ u) / (n * n if k == 0 else 1.0)
        hstep = max(1e-6, 0.2 * math.sqrt(max(var, 0.0)))
        a, _ = _points(pr, theta + hstep * u, quasistatic_hz)
        b, _ = _points(pr, theta - hstep * u, quasistatic_hz)
        for name in POINTS:
            g = (a[name][0] - b[name][0]) / (2 * hstep)
            if k == 0:
                grads[name][:n] = g  # d/d(shift of every ln k_p) = Σ_p ∂/∂ln k_p; the mean-ln-k* derivative
                grads[name][:n] /= n
            else:
                grads[name][n + k - 1] = g
    out = {}
    for name in POINTS:
        v, kind = p0[name]
        g = grads[name]
        se = float(math.sqrt(max(g @ cov @ g, 0.0))) if np.all(np.isfinite(g)) and math.isfinite(v) else math.nan
        out[name] = {"value": v, "se": se, "kind": kind,
                     "ci": None if not math.isfinite(se) else [v - Z95 * se, v + Z95 * se]}
    return out
