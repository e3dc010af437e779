"""D-ESBS from PPLN domain contrast (the equal-amplitude criterion of the paper).

With the signed response of the two domain orientations s_A = P + E and s_B = −P + E (piezo part P
flips with the polarisation, the bias-dependent part E does not), the *domain contrast*
C = |s_A| − |s_B| = s_A + s_B = 2E vanishes at the electrostatic blind spot. It is measured for
trace and retrace separately (friction offsets reverse with the scan direction) and for their
average (C_trace + C_retrace)/2, in which the friction term cancels; the D-ESBS of each is the
zero of a smooth fit of C versus position (:func:`nullspot.experiment.roots.zero_crossing`).

Segmentation of the domains uses the phase images: each image's dominant phase axis (doubled-angle
mean), the sign of cos(phase − axis), a 3×3 median filter, and alignment of the labels of all
images to one reference (so "domain A" is the same domain at every position), and by default one
consensus mask (majority vote) used for every image; images whose phase does not separate two
populations do not vote. A user mask
(True = domain A) replaces all of this. Pixels within ``wall_margin_px`` of a wall are excluded.

Units: images in metres (Asylum amplitude layers) give the contrast in pm; the local contrast
gradient at the D-ESBS is reported in pm/µm and normalised by the local signal amplitude
(|s_A| + |s_B|)/2 in %/µm, and the variation of the contrast across a Gaussian laser spot of
1/e² diameter ``spot_um`` (default 4 µm) centred on the D-ESBS in % of the signal.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import xarray as xr
from scipy import ndimage

from .errors import AnalysisError, DataFormatError, DataWarning
from .io import index_from_name, position_from_name, read_ibw, read_log
from .roots import PolyFit, ZeroCrossing, fit_poly, zero_crossing

__all__ = ["DESBSResult", "contrast_table", "d_esbs", "d_esbs_from_table", "domain_means",
           "find_layers", "load_images", "read_contrast_table", "segment_domains"]

SCANS = ("trace", "retrace")


def find_layers(ds: xr.Dataset) -> dict[str, dict[str, str]]:
    """Map ``{"trace": {"amplitude": name, "phase": name}, "retrace": {...}}`` from layer labels."""
    out: dict[str, dict[str, str]] = {"trace": {}, "retrace": {}}
    for name in ds.data_vars:
        low = str(name).lower()
        kind = "amplitude" if low.startswith(("amp", "mag")) else "phase" if low.startswith("phase") else None
        if kind is None:
            continue
        scan = "retrace" if "retrace" in low else "trace" if "trace" in low else None
        if scan and kind not in out[scan]:
            out[scan][kind] = str(name)
    for scan in SCANS:
        if set(out[scan]) != {"amplitude", "phase"}:
            out.pop(scan)
    if not out:
        raise DataFormatError("no Amplitude/Phase Trace or Retrace layers found (labels: "
                              + ", ".join(map(str, ds.data_vars)) + ")", ds.attrs.get("source"))
    return out


def _axis(z: np.ndarray) -> float:
    """Dominant axis (rad) of complex values, sign-free (doubled-angle mean)."""
    return 0.5 * float(np.angle(np.nansum(z**2)))


def segment_domains(phase_deg: np.ndarray, *, smooth_px: int = 3, min_fraction: float = 0.1):
    """Two-domain label image (bool) from a phase image, or None when the phase shows one domain."""
    ph = np.deg2rad(np.asarray(phase_deg, float))
    if ph.ndim != 2:
        raise AnalysisError("phase image must be 2-D")
    u = np.exp(1j * ph)
    th = _axis(u)
    c = np.cos(ph - th)
    lab = c > 0
    if smooth_px and smooth_px > 1:
        lab = ndimage.median_filter(lab.astype(np.uint8), size=smooth_px, mode="nearest") > 0
    frac = float(np.mean(lab))
    if min(frac, 1 - frac) < min_fraction:
        return None
    return lab


def wall_band(mask: np.ndarray, px: int) -> np.ndarray:
    """Pixels within ``px`` of a domain wall, on both sides alike (``px`` = 0: none)."""
    mask = np.asarray(mask, bool)
    edge = np.zeros_like(mask)
    dx = mask[:, 1:] != mask[:, :-1]
    dy = mask[1:, :] != mask[:-1, :]
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    if px <= 0:
        return np.zeros_like(mask)
    return ndimage.binary_dilation(edge, iterations=px - 1) if px > 1 else edge


def domain_means(amplitude, phase_deg, mask, *, projection: str = "axis", wall_margin_px: int = 2):
    """Signed means of domains A (mask True) and B: ``(s_A, s_B, se_A, se_B, amp_A, amp_B)``.

    ``projection="axis"``: the complex pixel values projected on the image's dominant phase axis,
    signed so that s_A − s_B > 0 (P > 0 in domain A); ``"cos"``: amplitude·cos(phase) as stored.
    """
    amp = np.asarray(amplitude, float)
    ph = np.deg2rad(np.asarray(phase_deg, float))
    z = amp * np.exp(1j * ph)
    band = wall_band(mask, wall_margin_px)
    mA = mask & ~band
    mB = ~mask & ~band
    if mA.sum() < 4 or mB.sum() < 4:
        raise AnalysisError("fewer than 4 pixels in a domain after excluding the walls")
    if projection == "axis":
        th = _axis(z)
        s = (z * np.exp(-1j * th)).real
        if np.nanmean(s[mA]) - np.nanmean(s[mB]) < 0:
            s = -s
    elif projection == "cos":
        s = (z).real
    else:
        raise AnalysisError(f"projection must be 'axis' or 'cos', got {projection!r}")
    sa, sb = s[mA], s[mB]
    sa, sb = sa[np.isfinite(sa)], sb[np.isfinite(sb)]
    return (float(np.mean(sa)), float(np.mean(sb)), float(np.std(sa, ddof=1) / math.sqrt(sa.size)),
            float(np.std(sb, ddof=1) / math.sqrt(sb.size)), float(np.nanmean(amp[mA])),
            float(np.nanmean(amp[mB])))


def load_images(
    paths: Sequence[str | Path], *, positions_um: Sequence[float] | None = None,
    log: str | Path | None = None, strict: bool = False,
) -> tuple[list[xr.Dataset], np.ndarray, list[dict]]:
    """Read .ibw images (files or folders) with positions: explicit > log (``image_path``
    basename, else row = trailing index) > ``_X<nm>_`` in the file name. Unreadable files are
    skipped with a reason (``strict``: raised)."""
    files: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            files.extend(sorted(q for q in p.glob("*.ibw") if q.is_file()))
        elif p.exists():
            files.append(p)
        else:
            raise DataFormatError("no such file or folder", p)
    if not files:
        raise DataFormatError("no .ibw images found")
    if positions_um is not None and len(positions_um) != len(files):
        raise DataFormatError(f"{len(positions_um)} explicit positions for {len(files)} images")
    logdf = read_log(log) if log is not None else None
    by_name = {}
    if logdf is not None and "image_path" in logdf.columns:
        for i, ip in enumerate(logdf["image_path"]):
            by_name[re.split(r"[\\/]", str(ip))[-1].lower()] = i
    images, pos, skipped = [], [], []
    for k, p in enumerate(files):
        why = None
        x = None
        if positions_um is not None:
            x = float(positions_um[k])
        elif logdf is not None:
            i = by_name.get(p.name.lower())
            if i is None:
                i = index_from_name(p.name)
            if i is None or i >= len(logdf):
                why = "no matching row in the log"
            else:
                x = float(logdf.iloc[i]["position_x_um"])
        else:
            x = position_from_name(p.name)
            if x is None:
                why = "no position (no _X<nm>_ in the name, no log, no explicit positions)"
        if why is None:
            try:
                ds = read_ibw(p)
                find_layers(ds)
            except DataFormatError as exc:
                if strict:
                    raise
                why = str(exc)
        if why is not None:
            if strict:
                raise DataFormatError(why, p)
            warnings.warn(f"skipped {p.name}: {why}", DataWarning, stacklevel=2)
            skipped.append({"file": str(p), "reason": why})
            continue
        images.append(ds)
        pos.append(x)
    if not images:
        raise DataFormatError("no usable image among the inputs")
    order = np.argsort(pos, kind="stable")
    return [images[i] for i in order], np.asarray(pos, float)[order], skipped


def contrast_table(
    images: Sequence[xr.Dataset], positions_um: Sequence[float], *, mask: np.ndarray | None = None,
    projection: str = "axis", wall_margin_px: int = 2, to_pm: float | None = None,
    per_image_masks: bool = False,
) -> xr.Dataset:
    """Per-position domain means (signed, amplitude, se) and contrasts for trace and retrace.

    Variables ``{scan}_a``, ``{scan}_b`` (signed means), ``{scan}_a_se``, ``{scan}_b_se``,
    ``{scan}_amp_a``, ``{scan}_amp_b`` (domain-averaged amplitude), ``contrast_{scan}`` and
    ``contrast_average`` (+ ``_se``), ``signal_{scan}`` = (|s_A|+|s_B|)/2, in pm when the images
    are in metres (``to_pm`` overrides the factor). Domain A is the one with the larger amplitude
    at the first position (trace). Segmentation (no ``mask``): the majority vote of the aligned
    phase labels of all images (the images cover one area, so a pixel keeps its domain while
    the electrostatic part changes sign — otherwise wall pixels would change sides and bias the
    means); ``per_image_masks=True`` segments each image alone (for drifting scans).
    """
    pos = np.asarray(positions_um, float)
    if len(images) != pos.size:
        raise AnalysisError(f"{pos.size} positions for {len(images)} images")
    if len(images) < 2:
        raise AnalysisError("the D-ESBS needs images at 2 or more positions")
    layers = [find_layers(im) for im in images]
    scans = [s for s in SCANS if all(s in lay for lay in layers)]
    if not scans:
        raise AnalysisError("no scan direction (trace/retrace) present in every image")
    shape = images[0][layers[0][scans[0]]["phase"]].shape
    if mask is not None:
        mask = np.asarray(mask, bool)
        if mask.shape != shape:
            raise AnalysisError(f"mask shape {mask.shape} differs from the image shape {shape}")
        masks = {(k, s): mask for k in range(len(images)) for s in scans}
        seg = "user mask"
    else:
        masks = _auto_masks(images, layers, scans, per_image_masks)
        seg = "phase (per image)" if per_image_masks else "phase (consensus of all images)"
    units = "pm"
    if to_pm is None:  # Asylum amplitude layers are in metres; anything larger is left as is
        a0 = np.nanmedian(np.abs(images[0][layers[0][scans[0]]["amplitude"]].values))
        to_pm, units = (1e12, "pm") if a0 < 1e-6 else (1.0, "a.u.")
    data = {}
    n = len(images)
    for s in scans:
        cols = np.full((6, n), np.nan)
        for k, im in enumerate(images):
            a = im[layers[k][s]["amplitude"]].values
            p = im[layers[k][s]["phase"]].values
            if a.shape != shape:
                raise AnalysisError(f"image {k} has shape {a.shape}, expected {shape}")
            cols[:, k] = domain_means(a, p, masks[(k, s)], projection=projection,
                                      wall_margin_px=wall_margin_px)
        cols *= to_pm
        data[s] = cols
    # domain A = larger amplitude at the first position of the first scan
    if data[scans[0]][4, 0] < data[scans[0]][5, 0]:
        for s in scans:
            c = data[s]
            data[s] = c[[1, 0, 3, 2, 5, 4]]
            if projection == "axis":
                data[s][:2] *= -1
    out = {}
    for s in scans:
        a, b, sa, sb, ampa, ampb = data[s]
        out[f"{s}_a"], out[f"{s}_b"] = ("position", a), ("position", b)
        out[f"{s}_a_se"], out[f"{s}_b_se"] = ("position", sa), ("position", sb)
        out[f"{s}_amp_a"], out[f"{s}_amp_b"] = ("position", ampa), ("position", ampb)
        out[f"contrast_{s}"] = ("position", a + b)
        out[f"contrast_{s}_se"] = ("position", np.hypot(sa, sb))
        out[f"signal_{s}"] = ("position", 0.5 * (np.abs(a) + np.abs(b)))
    _add_average(out, scans)
    ds = xr.Dataset(out, coords={"position": ("position", pos, {"units": "um"})})
    ds.attrs.update({"units": units, "segmentation": seg, "projection": projection,
                     "scans": list(scans)})
    return ds


def _add_average(out: dict, scans) -> None:
    if len(scans) == 2:
        out["contrast_average"] = ("position", 0.5 * (out["contrast_trace"][1] + out["contrast_retrace"][1]))
        out["contrast_average_se"] = ("position", 0.5 * np.hypot(out["contrast_trace_se"][1],
                                                                 out["contrast_retrace_se"][1]))
        out["signal_average"] = ("position", 0.5 * (out["signal_trace"][1] + out["signal_retrace"][1]))
    else:
        s = scans[0]
        out["contrast_average"] = out[f"contrast_{s}"]
        out["contrast_average_se"] = out[f"contrast_{s}_se"]
        out["signal_average"] = out[f"signal_{s}"]


def _auto_masks(images, layers, scans, per_image: bool = False) -> dict:
    labs = {}
    for k, im in enumerate(images):
        for s in scans:
            labs[(k, s)] = segment_domains(im[layers[k][s]["phase"]].values)
    good = [key for key, v in labs.items() if v is not None]
    if not good:
        raise AnalysisError("the phase images do not separate two domains at any position; "
                            "give a mask")
    # reference: the most balanced label image
    ref = labs[min(good, key=lambda key: abs(np.mean(labs[key]) - 0.5))]
    for key in good:
        if np.mean(labs[key] == ref) < 0.5:
            labs[key] = ~labs[key]
    consensus = np.mean([labs[key] for key in good], axis=0) > 0.5
    bad = [key for key in labs if labs[key] is None]
    if bad:
        warnings.warn(f"{len(bad)} image(s) without two phase domains: used the consensus mask",
                      DataWarning, stacklevel=3)
    if not per_image:
        return {key: consensus for key in labs}
    return {key: (consensus if v is None else v) for key, v in labs.items()}


# --------------------------------------------------------------------------------------------


@dataclass
class DESBSResult:
    """D-ESBS of trace, retrace and their average, with gradients and spot variation."""

    crossings: dict[str, ZeroCrossing]
    fits: dict[str, PolyFit]
    gradient_pm_per_um: dict[str, float | None]
    gradient_se_pm_per_um: dict[str, float | None]
    signal_pm: dict[str, float | None]
    gradient_pct_per_um: dict[str, float | None]
    spot_variation_pct: dict[str, float | None]
    spot_residual_pm: dict[str, float | None]
    spot_um: float
    table: xr.Dataset
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        d_um: dict = {}
        for k, zc in self.crossings.items():
            d_um[k] = zc.position
            d_um[f"{k}_ci_um"] = None if zc.ci is None else [float(v) for v in zc.ci]
            d_um[f"{k}_inside_span"] = bool(zc.inside_span)
        avg = "average"
        return {
            "d_esbs_um": d_um,
            "gradient_pm_per_um": self.gradient_pm_per_um.get(avg),
            "gradient_pct_per_um": self.gradient_pct_per_um.get(avg),
            "signal_pm": self.signal_pm.get(avg),
            "spot_diameter_um": self.spot_um,
            "spot_variation_pct": self.spot_variation_pct.get(avg),
            "per_scan": {k: {"d_esbs_um": zc.position,
                             "ci_um": None if zc.ci is None else [float(v) for v in zc.ci],
                             "inside_span": bool(zc.inside_span), "note": zc.note,
                             "gradient_pm_per_um": self.gradient_pm_per_um[k],
                             "gradient_se_pm_per_um": self.gradient_se_pm_per_um[k],
                             "gradient_pct_per_um": self.gradient_pct_per_um[k],
                             "signal_pm": self.signal_pm[k],
                             "spot_variation_pct": self.spot_variation_pct[k],
                             "spot_residual_pm": self.spot_residual_pm[k]}
                         for k, zc in self.crossings.items()},
            "positions_um": [float(v) for v in self.table["position"].values],
            "contrast_pm": {k: [_f(v) for v in self.table[f"contrast_{k}"].values]
                            for k in self.crossings},
            "n_positions": int(self.table.sizes["position"]),
            "notes": list(self.notes),
        }


def _f(v):
    return None if v is None or not math.isfinite(float(v)) else float(v)


def d_esbs(
    table: xr.Dataset, *, spot_um: float = 4.0, degree: int | str = "auto", max_degree: int = 3,
    level: float = 0.95, extrapolate: float = 0.5, bootstrap: int = 0,
) -> DESBSResult:
    """D-ESBS (trace, retrace, average) from a :func:`contrast_table` (or a table of means)."""
    pos = table["position"].values.astype(float)
    kinds = [k for k in ("trace", "retrace", "average") if f"contrast_{k}" in table]
    crossings, fits, grad, grad_se, sig, pct, var, resid = {}, {}, {}, {}, {}, {}, {}, {}
    notes = []
    sigma_spot = spot_um / 4.0  # 1/e² diameter → σ of the intensity profile
    for k in kinds:
        y = table[f"contrast_{k}"].values
        se = table[f"contrast_{k}_se"].values if f"contrast_{k}_se" in table else None
        zc, fit = zero_crossing(pos, y, se, degree=degree, max_degree=max_degree, level=level,
                                extrapolate=extrapolate, bootstrap=bootstrap)
        crossings[k], fits[k] = zc, fit
        if zc.position is None:
            grad[k] = grad_se[k] = sig[k] = pct[k] = var[k] = resid[k] = None
            notes.append(f"{k}: {zc.note}")
            continue
        x0 = zc.position
        g = float(fit.derivative(x0))
        # se of the derivative: gradient of dp/dx wrt the coefficients
        u = (x0 - fit.x_mid) / fit.x_scale
        dV = np.array([(fit.degree - j) * u ** max(fit.degree - j - 1, 0) if fit.degree - j > 0 else 0.0
                       for j in range(fit.degree + 1)]) / fit.x_scale
        gse = float(math.sqrt(max(dV @ fit.cov @ dV, 0.0)))
        sfit = fit_poly(pos, table[f"signal_{k}"].values, None, degree="auto", max_degree=2)
        a = float(sfit(x0))
        xs = np.linspace(x0 - 2.5 * sigma_spot, x0 + 2.5 * sigma_spot, 201)
        w = np.exp(-0.5 * ((xs - x0) / sigma_spot) ** 2)
        cs = fit(xs)
        grad[k], grad_se[k], sig[k] = g, gse, a
        pct[k] = 100 * g / a if a > 0 else None
        var[k] = (100 * abs(float(fit(x0 + spot_um / 2) - fit(x0 - spot_um / 2))) / a) if a > 0 else None
        resid[k] = float(np.sum(w * cs) / np.sum(w))
        if not zc.inside_span:
            notes.append(f"{k}: D-ESBS outside the measured span, extrapolated")
    return DESBSResult(crossings, fits, grad, grad_se, sig, pct, var, resid, spot_um, table, notes)


_TABLE_COLS = {
    "trace_a": ("trace_a", "trace_up", "trace_1", "trace_domain_a"),
    "trace_b": ("trace_b", "trace_down", "trace_2", "trace_domain_b"),
    "retrace_a": ("retrace_a", "retrace_up", "retrace_1", "retrace_domain_a"),
    "retrace_b": ("retrace_b", "retrace_down", "retrace_2", "retrace_domain_b"),
}


def read_contrast_table(source) -> xr.Dataset:
    """A table of per-domain means → the :func:`contrast_table` layout.

    ``source``: CSV path, ``pandas.DataFrame`` or mapping of columns. Columns: ``position_um``
    (or ``position_x_um``), ``trace_a``/``trace_b`` (aliases ``_up``/``_down``), optionally
    ``retrace_a``/``retrace_b`` and ``*_se`` errors, in pm. Signed means (any negative value)
    give C = s_A + s_B; amplitudes only (all ≥ 0) give C = A_A − A_B (the equal-amplitude curves).
    """
    import pandas as pd

    path = None
    if isinstance(source, (str, Path)):
        path = Path(source)
        try:
            df = pd.read_csv(path)
        except Exception as exc:  # pandas raises many types on malformed CSV
            raise DataFormatError(f"cannot read table ({type(exc).__name__}: {exc})", path) from None
    elif isinstance(source, Mapping):
        df = pd.DataFrame(dict(source))
    else:
        df = source
    cols = {c.strip().lower(): c for c in df.columns}
    pcol = cols.get("position_um") or cols.get("position_x_um") or cols.get("position")
    if pcol is None:
        raise DataFormatError("table needs a position_um column", path)

    def col(key):
        for alias in _TABLE_COLS[key]:
            if alias in cols:
                return cols[alias]
        return None

    try:
        pos = pd.to_numeric(df[pcol]).to_numpy(float)
    except (ValueError, TypeError):
        raise DataFormatError("position column is not numeric", path) from None
    out = {}
    scans = []
    for s in SCANS:
        ca, cb = col(f"{s}_a"), col(f"{s}_b")
        if ca is None or cb is None:
            continue
        try:
            a = pd.to_numeric(df[ca]).to_numpy(float)
            b = pd.to_numeric(df[cb]).to_numpy(float)
            sea = pd.to_numeric(df[cols[ca.lower() + "_se"]]).to_numpy(float) if ca.lower() + "_se" in cols else np.full(a.size, np.nan)
            seb = pd.to_numeric(df[cols[cb.lower() + "_se"]]).to_numpy(float) if cb.lower() + "_se" in cols else np.full(a.size, np.nan)
        except (ValueError, TypeError):
            raise DataFormatError(f"{s} columns are not numeric", path) from None
        signed = bool(np.nanmin(np.concatenate([a, b])) < 0)
        c = a + b if signed else a - b
        out[f"{s}_a"], out[f"{s}_b"] = ("position", a), ("position", b)
        out[f"{s}_amp_a"], out[f"{s}_amp_b"] = ("position", np.abs(a)), ("position", np.abs(b))
        out[f"contrast_{s}"] = ("position", c)
        se = np.hypot(sea, seb)
        out[f"contrast_{s}_se"] = ("position", np.where(np.isfinite(se), se, np.nan))
        out[f"signal_{s}"] = ("position", 0.5 * (np.abs(a) + np.abs(b)))
        scans.append(s)
    if not scans:
        raise DataFormatError("table needs trace_a/trace_b (or _up/_down) columns", path)
    _add_average(out, scans)
    ds = xr.Dataset(out, coords={"position": ("position", pos, {"units": "um"})})
    ds = ds.sortby("position")
    for k in list(ds.data_vars):
        if k.endswith("_se") and np.all(np.isnan(ds[k].values)):
            ds = ds.drop_vars(k)
    ds.attrs.update({"units": "pm", "segmentation": "table", "scans": scans})
    return ds


def d_esbs_from_table(source, **kw) -> DESBSResult:
    """:func:`read_contrast_table` then :func:`d_esbs`."""
    return d_esbs(read_contrast_table(source), **kw)
