"""Probe-variability error budget: Monte Carlo over geometry tolerances and a contact-stiffness range.

Each sample draws the probe's L, w, H, φ, Δx, k from normal distributions about the nominal values
(σ = the given tolerances; the free resonance is kept, so the mass follows k) and k* log-uniformly
from the given range, with the elastic-tip contact (m4). It records the D-NS, the D-ESBS, their
separation, the apparent-piezoresponse error gradient at the sample's own D-ESBS (pm/V per µm and
%/µm), and the electrostatic error left when the laser is parked at the *nominal* probe's D-ESBS for
that k* (spot-averaged, pm/V and % of the piezo signal). Samples are independent executor tasks.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ..contact import Contact
from ..errors import NullspotError, ParameterError
from ..nulls import operating_points
from ..parallel import run_tasks
from ..probe import Probe
from .provenance import labelled
from .sensitivity import laser_position_error

TOLERANCE_FIELDS = ("length", "width", "tip_height", "tilt", "tip_setback", "spring_constant")


def _es_at(probe, contact, x_over_l, d33, vac, dv, spot):
    r = laser_position_error(probe, contact, "m4", d33, vac, dv, spot_diameter_um=spot,
                             x_over_l=np.linspace(0.8, 1.0, 401))
    xl = r.x_over_l.values
    err = np.interp(x_over_l, xl, np.abs(r.spot_es_error_pm_per_v.values))
    sig = np.interp(x_over_l, xl, np.abs(r.spot_piezo_pm_per_v.values))
    return r, float(err), float(sig)


def _sample(args) -> dict:
    nominal, changes, k_star, kcone, d33, vac, dv, spot = args
    contact = Contact.isotropic(k_star, tip_model="cone-full", cone_lateral_stiffness=kcone)
    try:
        p = nominal.replace(**changes)
        o = operating_points(p, contact, "m4")
        on = operating_points(nominal, contact, "m4")
    except NullspotError as exc:
        return {"error": str(exc)}
    out = {"error": "", "d_ns_from_end_um": o.d_ns.from_end_um, "d_esbs_from_end_um": math.nan,
           "separation_um": math.nan, "gradient_pm_per_v_per_um": math.nan, "gradient_pct_per_um": math.nan,
           "parked_error_pm_per_v": math.nan, "parked_error_pct": math.nan, "desbs_interior": o.d_esbs.kind == "interior"}
    if o.d_esbs.kind == "interior":
        r, _, _ = _es_at(p, contact, o.d_esbs.x_over_l, d33, vac, dv, spot)
        i = int(np.argmin(np.abs(r.x_over_l.values - o.d_esbs.x_over_l)))
        out.update({"d_esbs_from_end_um": o.d_esbs.from_end_um,
                    "separation_um": o.separation_um,
                    "gradient_pm_per_v_per_um": float(r.es_error_gradient_pm_per_v_per_um.values[i]),
                    "gradient_pct_per_um": float(r.es_error_gradient_pct_per_um.values[i])})
    if on.d_esbs.kind == "interior":
        # the laser sits where the nominal probe's blind spot is, measured from the free end
        x_park = 1.0 - on.d_esbs.from_end_um * 1e-6 / p.length
        _, err, sig = _es_at(p, contact, x_park, d33, vac, dv, spot)
        out.update({"parked_error_pm_per_v": err, "parked_error_pct": 100 * err / sig if sig else math.nan})
    return out


def error_budget(
    nominal: Probe,
    tolerances: dict[str, float],
    k_star_range: tuple[float, float] = (2e3, 1e5),
    samples: int = 200,
    *,
    kcone: float = 2e3,
    d33_pm_per_v: float = 12.0,
    ac_voltage: float = 1.0,
    potential_difference: float = 1.0,
    spot_diameter_um: float = 4.0,
    threshold_pm_per_v: float | None = None,
    threshold_pct: float | None = None,
    seed: int = 0,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
) -> xr.Dataset:
    """Monte Carlo of D-NS, D-ESBS, separation and laser-misplacement errors (dim ``sample``)."""
    bad = [k for k in tolerances if k not in TOLERANCE_FIELDS]
    if bad:
        raise ParameterError(f"tolerance on unknown probe field(s) {bad}; use {', '.join(TOLERANCE_FIELDS)}")
    if any(not (math.isfinite(v) and v >= 0) for v in tolerances.values()):
        raise ParameterError("tolerances must be finite standard deviations ≥ 0")
    lo, hi = k_star_range
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise ParameterError(f"k* range must satisfy 0 < min ≤ max, got {lo:g}:{hi:g}")
    if samples < 1:
        raise ParameterError("samples must be ≥ 1")
    rng = np.random.default_rng(seed)
    tasks = []
    draws = {k: [] for k in TOLERANCE_FIELDS}
    kstars = np.exp(rng.uniform(math.log(lo), math.log(hi), samples))
    for i in range(samples):
        changes = {k: float(getattr(nominal, k) + rng.normal(0.0, s)) for k, s in tolerances.items()}
        for k in TOLERANCE_FIELDS:
            draws[k].append(changes.get(k, getattr(nominal, k)))
        tasks.append((nominal, changes, float(kstars[i]), kcone, d33_pm_per_v, ac_voltage, potential_difference,
                      spot_diameter_um))
    res = run_tasks(_sample, tasks, scheduler=scheduler, workers=workers, progress=progress, desc="budget",
                    serial_below=32)
    keys = ("d_ns_from_end_um", "d_esbs_from_end_um", "separation_um", "gradient_pm_per_v_per_um",
            "gradient_pct_per_um", "parked_error_pm_per_v", "parked_error_pct")
    data = {k: ("sample", np.array([r.get(k, math.nan) for r in res], float)) for k in keys}
    data["desbs_interior"] = ("sample", np.array([bool(r.get("desbs_interior", False)) for r in res]))
    data["error"] = ("sample", np.array([r["error"] for r in res], dtype=str))
    data["k_star"] = ("sample", kstars, {"units": "N/m"})
    for k, v in draws.items():
        data[k] = ("sample", np.array(v))
    ds = labelled(xr.Dataset(data, coords={"sample": np.arange(samples)}), nominal, None, "m4",
                  tip_model="cone-full", contact_cone_lateral_stiffness=kcone, d33_pm_per_v=d33_pm_per_v,
                  ac_voltage=ac_voltage, potential_difference=potential_difference, spot_diameter_um=spot_diameter_um)
    ok = ds.parked_error_pm_per_v.values[np.isfinite(ds.parked_error_pm_per_v.values)]
    okp = ds.parked_error_pct.values[np.isfinite(ds.parked_error_pct.values)]
    ds.attrs.update({"tolerances": str(tolerances), "k_star_min": lo, "k_star_max": hi, "seed": seed,
                     "samples": samples, "fraction_with_interior_desbs": float(ds.desbs_interior.mean())})
    if threshold_pm_per_v is not None:
        ds.attrs["threshold_pm_per_v"] = threshold_pm_per_v
        ds.attrs["p_error_above_threshold_pm"] = float(np.mean(ok > threshold_pm_per_v)) if ok.size else math.nan
    if threshold_pct is not None:
        ds.attrs["threshold_pct"] = threshold_pct
        ds.attrs["p_error_above_threshold_pct"] = float(np.mean(okp > threshold_pct)) if okp.size else math.nan
    return ds


def summarize(ds: xr.Dataset) -> dict:
    """Means, standard deviations and 5/50/95 % quantiles of every recorded quantity."""
    out = {}
    for k in ("d_ns_from_end_um", "d_esbs_from_end_um", "separation_um", "gradient_pm_per_v_per_um",
              "gradient_pct_per_um", "parked_error_pm_per_v", "parked_error_pct"):
        v = ds[k].values
        v = v[np.isfinite(v)]
        out[k] = ({"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
                   "p05": float(np.quantile(v, 0.05)), "p50": float(np.quantile(v, 0.5)),
                   "p95": float(np.quantile(v, 0.95))} if v.size else {"n": 0})
    for k in ("fraction_with_interior_desbs", "p_error_above_threshold_pm", "p_error_above_threshold_pct",
              "threshold_pm_per_v", "threshold_pct"):
        if k in ds.attrs:
            out[k] = ds.attrs[k]
    out["samples"] = int(ds.sizes["sample"])
    out["failed_samples"] = int((ds.error.values != "").sum())
    return out
