"""Fit the beam model to a measured spectrogram (positions × frequencies, amplitude and phase).

Model: S(p, f) = a·Z_piezo(x(p), f) + b·Z_es(x(p), f), the spot-averaged detected responses to the
piezo and body-electrostatic drives, with x(p) = L − origin + p (stage position p in µm). The
complex a (instrument gain and phase) and b are linear and are eliminated at every step (variable
projection); the nonlinear parameters — log k*, log c1, the stage origin, and optionally log k_cone,
tilt and tip setback — are fitted by least squares. Uncertainties: σ² (JᵀJ)⁻¹ with σ² from the
residual. The fitted probe then predicts the null spot and blind spot with delta-method intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr
from scipy.optimize import least_squares

from ..contact import Contact
from ..drive import Drive
from ..errors import NullspotError, ParameterError
from ..probe import Probe
from ..resonance import resonances
from ..solver import BeamModel
from .detection import DETECTIONS, detect, refined_min, refined_zero

OPTIONAL = ("kcone", "tilt", "setback")


class FitError(NullspotError, ValueError):
    """The spectrogram cannot be fitted."""


@dataclass
class SweepFit:
    names: list[str]
    values: dict[str, float]
    errors: dict[str, float]
    covariance: np.ndarray
    es_to_piezo: complex
    chi2_reduced: float
    prediction: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        def f(v):
            return None if v is None or not math.isfinite(v) else float(v)

        return {"parameters": {n: {"value": f(self.values[n]), "stderr": f(self.errors[n])} for n in self.names},
                "es_to_piezo_ratio": {"real": self.es_to_piezo.real, "imag": self.es_to_piezo.imag},
                "chi2_reduced": f(self.chi2_reduced), **self.prediction}


class _Model:
    def __init__(self, probe, template, model, detection, spot_um, names):
        self.probe, self.template, self.model = probe, template, model
        self.detection, self.spot_um, self.names = detection, spot_um, names

    def unpack(self, theta):
        d = dict(zip(self.names, theta))
        probe = self.probe
        if "tilt" in d:
            probe = probe.replace(tilt=math.radians(d["tilt"]))
        if "setback" in d:
            probe = probe.replace(tip_setback=d["setback"] * 1e-6)
        c = self.template.replace(normal_stiffness=math.exp(d["log_k"]), normal_damping=math.exp(d["log_c1"]))
        if "kcone" in d:
            c = c.replace(cone_lateral_stiffness=math.exp(d["kcone"]))
        return probe, c, d["origin"]

    def basis(self, theta, pos_um, f):
        probe, c, origin = self.unpack(theta)
        x = probe.length - origin * 1e-6 + np.asarray(pos_um) * 1e-6
        if np.any(x < 0) or np.any(x > probe.length):
            raise FitError("the stage origin puts measured positions off the lever")
        d = detect(probe, c, self.model, self.detection, self.spot_um, f, x,
                   {"p": Drive(sample_normal=1e-12), "e": Drive.body_electrostatic(1.0, 1.0)})
        return d["p"].T, d["e"].T  # (position, frequency)


def fit_sweep(spec: xr.Dataset, probe: Probe, *, contact: Contact | None = None, model: str = "m4",
              detection: str = "displacement", spot_diameter_um: float = 4.0, origin_from_end_um: float = 35.0,
              k_star: float | None = None, c1: float = 1.5e-4, free: tuple[str, ...] = (), max_frequencies: int = 160,
              quasistatic_hz: float = 30e3) -> SweepFit:
    """Fit ``spec`` (a :func:`nullspot.experiment.spectrogram`) and predict NS/ESBS with intervals."""
    if detection not in DETECTIONS:
        raise ParameterError(f"detection must be one of {', '.join(DETECTIONS)}")
    bad = [n for n in free if n not in OPTIONAL]
    if bad:
        raise ParameterError(f"unknown free parameter(s) {bad}; optional ones: {', '.join(OPTIONAL)}")
    if "response" not in spec or spec.sizes.get("position", 0) < 3:
        raise FitError("the spectrogram needs a complex 'response' at ≥ 3 positions")
    pos = spec["position"].values.astype(float)
    f_all = spec["frequency"].values.astype(float)
    step = max(1, f_all.size // max_frequencies)
    f = f_all[::step]
    s = spec["response"].values[:, ::step]
    template = contact or Contact.isotropic(1e4, tip_model="cone-full")
    if k_star is None:  # start from the measured peak frequency
        from .calibrate import calibrate_contact

        peak = float(f_all[np.argmax(np.abs(spec["response"].values).sum(axis=0))])
        try:
            k_star = calibrate_contact(probe, peak, None, template.lateral_ratio or 0.0, model, template.tip_model)["k1_n_per_m"]
        except NullspotError:
            k_star = 1e4
    names = ["log_k", "log_c1", "origin"] + [n for n in OPTIONAL if n in free]
    start = {"log_k": math.log(k_star), "log_c1": math.log(c1), "origin": origin_from_end_um,
             "kcone": math.log(template.cone_lateral_stiffness), "tilt": math.degrees(probe.tilt),
             "setback": probe.tip_setback * 1e6}
    # bounds: every measured position must fall on the lever (origin ≥ the largest position)
    L_um = probe.length * 1e6
    lo_b = {"log_k": math.log(1.0), "log_c1": math.log(1e-9), "origin": pos.max() + 1e-3,
            "kcone": math.log(10.0), "tilt": -45.0, "setback": 0.0}
    hi_b = {"log_k": math.log(1e9), "log_c1": math.log(1e-1), "origin": L_um + pos.min() - 1e-3,
            "kcone": math.log(1e7), "tilt": 45.0, "setback": 0.5 * L_um}
    start["origin"] = min(max(start["origin"], lo_b["origin"] + 0.5), hi_b["origin"])
    theta0 = np.array([start[n] for n in names])
    bounds = ([lo_b[n] for n in names], [hi_b[n] for n in names])
    m = _Model(probe, template, model, detection, spot_diameter_um, names)
    scale = np.median(np.abs(s))

    def project(theta):
        bp, be = m.basis(theta, pos, f)
        a = np.stack([bp.ravel(), be.ravel()], axis=1)
        coef, *_ = np.linalg.lstsq(a, s.ravel(), rcond=None)
        return coef, s.ravel() - a @ coef

    def resid(theta):
        try:
            _, r = project(theta)
        except (NullspotError, np.linalg.LinAlgError):
            return np.full(2 * s.size, 1e3)
        r = r / scale
        return np.concatenate([r.real, r.imag])

    steps = np.array([0.05 if n.startswith("log") or n == "kcone" else 0.2 for n in names])
    sol = least_squares(resid, theta0, x_scale=steps, diff_step=1e-4, xtol=1e-10, ftol=1e-10, max_nfev=200,
                        bounds=bounds)
    if not sol.success and sol.status <= 0:
        raise FitError(f"the fit did not converge: {sol.message}")
    dof = max(sol.fun.size - len(names) - 4, 1)
    chi2 = float(np.sum(sol.fun**2) / dof)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * chi2
    except np.linalg.LinAlgError:
        raise FitError("the fit is degenerate (parameters not identifiable from this sweep)") from None
    coef, _ = project(sol.x)
    values = dict(zip(names, sol.x.tolist()))
    errors = dict(zip(names, np.sqrt(np.maximum(np.diag(cov), 0)).tolist()))
    fit = SweepFit(names, values, errors, cov, complex(coef[1] / coef[0]), chi2)
    fit.prediction = _predict(m, sol.x, cov, complex(coef[1] / coef[0]), (pos.min(), pos.max()), quasistatic_hz)
    return fit


def _nulls(m: _Model, theta, ratio: complex, span, quasistatic_hz):
    probe, c, origin = m.unpack(theta)
    res = resonances(BeamModel(probe, c, m.model))[0]
    lo, hi = span[0] - 10.0, span[1] + 10.0
    x0 = probe.length - origin * 1e-6
    xs = np.linspace(max(x0 + lo * 1e-6, 0.0), min(x0 + hi * 1e-6, probe.length), 801)
    p = (xs - x0) * 1e6
    drives = {"p": Drive(sample_normal=1e-12), "e": Drive.body_electrostatic(1.0, 1.0)}
    on = detect(probe, c, m.model, m.detection, m.spot_um, [res.natural_frequency], xs, drives)  # no peak: |ω*|/2π
    tune = np.abs(on["p"][0] + ratio * on["e"][0])
    q = detect(probe, c, m.model, m.detection, m.spot_um, [quasistatic_hz], xs, drives)
    ref = np.exp(-1j * np.angle(np.mean(q["p"][0])))

    def at(p_um, f):
        return detect(probe, c, m.model, m.detection, m.spot_um, [f], [x0 + p_um * 1e-6], drives)

    def tune_at(p_um):
        d = at(p_um, res.natural_frequency)
        return float(abs(d["p"][0, 0] + ratio * d["e"][0, 0]))

    ns = refined_min(tune_at, p, tune)
    esbs = refined_zero(lambda p_um: float((at(p_um, quasistatic_hz)["e"][0, 0] * ref).real), p,
                        (q["e"][0] * ref).real)
    return ns, esbs, res.natural_frequency, c.normal_stiffness


def _predict(m: _Model, theta, cov, ratio, span, quasistatic_hz) -> dict[str, Any]:
    ns0, es0, f0, k0 = _nulls(m, theta, ratio, span, quasistatic_hz)
    grads_ns, grads_es = [], []
    for j in range(len(theta)):
        h = max(1e-3, 0.1 * math.sqrt(max(cov[j, j], 0)))
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        a, b = _nulls(m, tp, ratio, span, quasistatic_hz), _nulls(m, tm, ratio, span, quasistatic_hz)
        grads_ns.append((a[0] - b[0]) / (2 * h))
        grads_es.append((a[1] - b[1]) / (2 * h) if a[1] is not None and b[1] is not None and es0 is not None else math.nan)
    g_ns, g_es = np.array(grads_ns), np.array(grads_es)
    se_ns = float(math.sqrt(max(g_ns @ cov @ g_ns, 0)))
    se_es = float(math.sqrt(max(g_es @ cov @ g_es, 0))) if np.all(np.isfinite(g_es)) else math.nan
    z = 1.959963984540054

    def ci(v, se):
        return None if v is None or not math.isfinite(se) else [v - z * se, v + z * se]

    return {"k_star_n_per_m": k0, "f_cr_hz": f0,
            "ns_um": ns0, "ns_ci_um": ci(ns0, se_ns),
            "esbs_um": es0, "esbs_ci_um": ci(es0, se_es), "detection": m.detection}
