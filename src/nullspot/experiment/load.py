"""Load series: D-NS and D-ESBS versus load, contact resonance versus load with the onset of
frequency saturation (the paper's criterion for the hard-indentation regime, Fig. S4), and the
domain-averaged amplitude versus position per load (Figs. 3e, 4e).

The contact resonance f_CR of a load is the f0 of one oscillator fitted jointly to every tune of the
sweep (:func:`nullspot.dho.fit_shared_oscillator`, :func:`sweep_mean`): the modulus |f*| of the damped
mode's complex eigenfrequency, a property of the contact alone. It is not the frequency of the largest |z|, which lies f0/(4Q²) lower and moves with the
detection position and the background (≈ 5 Hz at Q ≈ 90): compare it with |f*| of a model
(``Resonance.complex_frequency``), not with ``Resonance.frequency``.

A run folder holds one sub-folder per load (``…1000nN…``) with the tunes, their log and
optionally the PFM images; a flat folder whose file names carry ``_L<load>nN`` works too.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .desbs import DESBSResult
from .errors import AnalysisError, DataFormatError, DataWarning
from .io import find_log, load_from_name, read_log
from .jsonable import finite_or_none
from .pipeline import SweepResult, analyze_contrast, analyze_sweep

__all__ = ["LoadSeries", "analyze_load", "saturation_onset", "sweep_mean"]


def saturation_onset(loads, freqs, *, slope_fraction: float = 0.2) -> dict:
    """Onset of contact-resonance saturation: the first load from which the local slope
    df/dload stays below ``slope_fraction`` of the steepest slope of the series.

    Returns ``{"onset_nN": value or None, "saturated": bool, "slopes_hz_per_nN": [...]}``;
    needs ≥ 3 loads. None when the slope never falls that low (not yet saturated).
    """
    L = np.asarray(loads, float)
    F = np.asarray(freqs, float)
    ok = np.isfinite(L) & np.isfinite(F)
    L, F = L[ok], F[ok]
    o = np.argsort(L)
    L, F = L[o], F[o]
    if L.size < 3:
        return {"onset_nN": None, "saturated": False, "slopes_hz_per_nN": [],
                "note": "fewer than 3 loads"}
    slopes = np.diff(F) / np.diff(L)
    smax = np.max(slopes)
    if smax <= 0:
        return {"onset_nN": float(L[0]), "saturated": True, "slopes_hz_per_nN": slopes.tolist(),
                "note": "no stiffening over the series"}
    low = slopes < slope_fraction * smax
    onset = None
    for i in range(slopes.size):
        if low[i:].all():
            onset = float(L[i])
            break
    return {"onset_nN": onset, "saturated": onset is not None,
            "slopes_hz_per_nN": slopes.tolist(),
            "note": f"slope below {slope_fraction:.0%} of the steepest ({smax:.3g} Hz/nN)"}


#: per-position branch quantities that belong to the sweep's one resonance (its pole): their sweep
#: value is the shared-pole fit's (:func:`nullspot.experiment.branches.contact_resonance`)
_POLE = {"resonance_hz": ("f_cr_hz", "f_cr_se_hz"), "q_factor": ("f_cr_q", "f_cr_q_se")}


def sweep_mean(branches, name: str = "resonance_hz") -> tuple[float, float]:
    """One value and its standard error of a per-position branch quantity for a whole sweep.

    The contact resonance ``resonance_hz`` and ``q_factor`` are properties of the pole, the same at
    every laser position: their value is the joint fit of one oscillator to every tune of the sweep
    that :func:`~nullspot.experiment.branches.fit_branches` stores (``f_cr_hz`` ± ``f_cr_se_hz``,
    ``f_cr_q`` ± ``f_cr_q_se``): f_CR is the pole modulus |f*|, not the amplitude-peak frequency.
    (A mean of the per-position f0 is not: next to the null each tune's own fit is biased by the
    background and its error is 10–100× the others'.) Other quantities (and branches without the
    joint fit): the inverse-variance weighted mean over the positions where it was measured, its
    error scaled by the Birge ratio √χ²ᵣ of the positions about it when above 1. (NaN, NaN) when no
    position has it."""
    keys = _POLE.get(name)
    if keys is not None and keys[0] in branches.attrs:
        return float(branches.attrs[keys[0]]), float(branches.attrs[keys[1]])
    v = branches[name].values
    se = branches[f"{name}_se"].values
    ok = np.isfinite(v) & np.isfinite(se) & (se > 0)
    if not ok.any():
        return math.nan, math.nan
    w = 1 / se[ok] ** 2
    mean = float(np.sum(w * v[ok]) / np.sum(w))
    err = math.sqrt(1 / np.sum(w))
    if ok.sum() > 1:
        birge = math.sqrt(float(np.sum(w * (v[ok] - mean) ** 2)) / (ok.sum() - 1))
        err *= max(birge, 1.0)
    return mean, float(err)


@dataclass
class LoadSeries:
    """D-NS, D-ESBS and f_CR per load of a run folder (Figs. 3d, 4d, S4), from :func:`analyze_load`."""
    loads_nn: np.ndarray
    sweeps: list[SweepResult | None]
    contrasts: list[DESBSResult | None]
    f_cr_hz: np.ndarray
    f_cr_se_hz: np.ndarray
    saturation: dict
    folders: list[str]
    skipped: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        """The ``nullspot analyze-load --json`` object: one row per load and the saturation onset."""
        n = finite_or_none
        rows = []
        for k, L in enumerate(self.loads_nn):
            sw, ct = self.sweeps[k], self.contrasts[k]
            row = {"load_nN": n(L), "folder": self.folders[k], "f_cr_hz": n(self.f_cr_hz[k]),
                   "f_cr_se_hz": n(self.f_cr_se_hz[k])}
            if sw is not None:
                a = sw.branches.attrs
                row.update({key: n(a.get(key, math.nan)) for key in
                            ("f_cr_chi2_reduced", "f_cr_drift_hz_per_um", "f_cr_position_um")})
                row["f_cr_note"] = str(a.get("f_cr_note", ""))
                d = sw.dns.to_dict()
                row.update({k: d[k] for k in ("d_ns_um", "d_ns_ci_um", "d_ns_inside_span", "beyond_free_end",
                                              "beyond_free_end_um", "beyond_free_end_ci_um")})
                row["n_positions"] = int(sw.branches.sizes["position"])
            if ct is not None:
                cd = ct.to_dict()
                row["d_esbs_um"] = cd["d_esbs_um"]
                row["gradient_pm_per_um"] = cd["gradient_pm_per_um"]
                row["gradient_pct_per_um"] = cd["gradient_pct_per_um"]
                t = ct.table
                row["domain_amplitude_pm"] = {
                    "positions_um": [float(v) for v in t["position"].values],
                    **{f"{s}_{d}": [n(v) for v in t[f"{s}_amp_{d}"].values]
                       for s in t.attrs.get("scans", []) for d in ("a", "b")}}
            rows.append(row)
        return {"loads": rows, "loads_nN": [n(v) for v in self.loads_nn],
                "d_ns_um": [r.get("d_ns_um") for r in rows],
                "d_esbs_um": [r.get("d_esbs_um") for r in rows],
                "f_cr_hz": [n(v) for v in self.f_cr_hz], "saturation": self.saturation,
                "skipped": self.skipped}


def _folder_log(folder: Path):
    """The folder's sweep log, read once for the load, the sweep and the contrast analysis: the
    parsed log, its path when it cannot be parsed (the analyses then name the problem), or None."""
    log = find_log(folder)
    if log is None:
        return None
    try:
        return read_log(log)
    except DataFormatError:
        return log


def _load_of(folder: Path, log=None) -> float | None:
    df = log if hasattr(log, "columns") else None
    if df is not None and "load_nN" in df.columns and np.isfinite(df["load_nN"]).any():
        return float(np.nanmedian(df["load_nN"].to_numpy(float)))
    v = load_from_name("_L" + folder.name) if re.search(r"\d+nN", folder.name, re.I) else None
    if v is None:
        m = re.search(r"(\d+(?:p\d+)?)\s*nN", folder.name, re.I)
        v = float(m.group(1).replace("p", ".")) if m else None
    if v is None:
        tunes = sorted(folder.glob("Tune*.txt"))
        v = load_from_name(tunes[0].name) if tunes else None
    return v


def analyze_load(run_dir: str | Path, *, slope_fraction: float = 0.2,
                 free_end_um: float | None = None) -> LoadSeries:
    """Analyse every load folder of a run (see module doc); ``free_end_um``: stage position of the
    free end (zeros beyond it are reported as ``beyond_free_end``)."""
    run = Path(run_dir)
    if not run.is_dir():
        raise DataFormatError("not a folder", run)
    subs = sorted(p for p in run.iterdir() if p.is_dir() and any(p.glob("*.txt")))
    groups: list[tuple[float, Path, list[Path]]] = []
    skipped: list[dict] = []
    logs: dict[Path, object] = {}
    if subs:
        for p in subs:
            logs[p] = _folder_log(p)
            L = _load_of(p, logs[p])
            if L is None:
                skipped.append({"file": str(p), "reason": "no load (log load_nN, folder or file name)"})
                continue
            groups.append((L, p, [p]))
    else:
        by: dict[float, list[Path]] = {}
        for t in sorted(run.glob("Tune*.txt")):
            L = load_from_name(t.name)
            if L is None:
                skipped.append({"file": str(t), "reason": "no _L<load>nN in the file name"})
                continue
            by.setdefault(L, []).append(t)
        groups = [(L, run, files) for L, files in sorted(by.items())]
    if not groups:
        raise AnalysisError(f"no load folders with tunes in {run}")
    groups.sort(key=lambda g: g[0])
    loads, sweeps, contrasts, fcr, fse, folders = [], [], [], [], [], []
    for L, folder, inputs in groups:
        sw = ct = None
        try:
            sw = analyze_sweep(inputs, log=logs.get(folder) if inputs == [folder] else None,
                               free_end_um=free_end_um)
            skipped.extend(sw.skipped)
        except (DataFormatError, AnalysisError) as exc:
            warnings.warn(f"load {L:g} nN: sweep not analysed ({exc})", DataWarning, stacklevel=2)
            skipped.append({"file": str(folder), "reason": f"sweep: {exc}"})
        if inputs == [folder] and any(folder.glob("*.ibw")):
            try:
                ct, sk = analyze_contrast([folder], log=logs.get(folder), free_end_um=free_end_um)
                skipped.extend(sk)
            except (DataFormatError, AnalysisError) as exc:
                skipped.append({"file": str(folder), "reason": f"contrast: {exc}"})
        f, s = sweep_mean(sw.branches, "resonance_hz") if sw is not None else (math.nan, math.nan)
        loads.append(L)
        sweeps.append(sw)
        contrasts.append(ct)
        fcr.append(f)
        fse.append(s)
        folders.append(str(folder))
    sat = saturation_onset(loads, fcr, slope_fraction=slope_fraction)
    return LoadSeries(np.asarray(loads, float), sweeps, contrasts, np.asarray(fcr), np.asarray(fse),
                      sat, folders, skipped)
