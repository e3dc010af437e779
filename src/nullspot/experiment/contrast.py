"""The domain-contrast table: per position, the signed means of the two domains and their
contrast C = s_A + s_B for trace, retrace and their average, from PFM images or from a table of
per-domain means.

With s_A = P + E and s_B = −P + E (piezo part P flips with the polarisation, the bias-dependent
part E does not), C = |s_A| − |s_B| = s_A + s_B = 2E vanishes at the electrostatic blind spot
(:mod:`.desbs`). Trace and retrace are kept apart (friction offsets reverse with the scan
direction) and averaged, (C_trace + C_retrace)/2, in which the friction term cancels.

Units: images in metres (Asylum amplitude layers) give the table in pm.
"""

from __future__ import annotations

import warnings
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..errors import ParameterError
from .domain_means import domain_means
from .errors import AnalysisError, DataFormatError, DataWarning
from .io.ibw import SCANS, find_layers
from .segmentation import consensus_masks, domain_labels, segment_domains

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["contrast_table", "read_contrast_table", "screen_images"]


def screen_images(
    images: Sequence[xr.Dataset], positions_um: Sequence[float],
) -> tuple[list[xr.Dataset], np.ndarray, list[dict], dict]:
    """Per-image quality checks before the contrast table: (images, positions, skipped, labels).

    ``labels``: the domain labels (:func:`~.segmentation.domain_labels`) of the kept images,
    ``{(index among the kept images, scan): bool image}``, for :func:`contrast_table`'s
    ``labels`` (each image is segmented once).

    An image is skipped, named (its ``source``) with the reason in ``skipped`` and in a
    :class:`DataWarning`, when its position is not a finite number, when it lacks a scan
    direction (trace/retrace amplitude and phase layers) that most images have, when its layers
    differ in shape from each other or from the most common image shape, when an amplitude or
    phase pixel is not finite, or when the phase of a scan shows a single domain (:func:`~.segmentation.segment_domains`: the two domains cannot be
    told apart, so its domain means would be wrong). Fewer than 2 usable images →
    :class:`AnalysisError` listing the reasons.
    """
    pos = np.asarray(positions_um, float)
    if len(images) != pos.size:
        raise AnalysisError(f"{pos.size} positions for {len(images)} images")
    n = len(images)
    why: list[str | None] = [None] * n
    layers: list[dict] = []
    for k, im in enumerate(images):
        try:
            layers.append(find_layers(im))
        except DataFormatError as exc:
            layers.append({})
            why[k] = str(exc)
        if why[k] is None and not np.isfinite(pos[k]):
            why[k] = f"position is not a number ({pos[k]})"

    def alive():
        return [k for k in range(n) if why[k] is None]

    have = Counter(s for k in alive() for s in layers[k])
    scans = [s for s in SCANS if 2 * have[s] > len(alive())] or \
        [max(SCANS, key=lambda s: have[s])] if have else []
    for k in alive():
        missing = [s for s in scans if s not in layers[k]]
        if missing:
            why[k] = (f"no {' or '.join(missing)} amplitude/phase layers "
                      f"({have[missing[0]]} of {len(alive())} images have them)")
    shapes = {k: {images[k][layers[k][s][c]].shape for s in scans for c in ("amplitude", "phase")}
              for k in alive()}
    for k in alive():
        if len(shapes[k]) > 1:
            why[k] = f"layers of different shapes {sorted(shapes[k])}"
    common = Counter(next(iter(shapes[k])) for k in alive()).most_common(1)
    for k in alive():
        if common and next(iter(shapes[k])) != common[0][0]:
            why[k] = (f"shape {next(iter(shapes[k]))} differs from the other images' "
                      f"{common[0][0]}")
    labels = {}
    for k in alive():
        for s in scans:
            ph = images[k][layers[k][s]["phase"]].values
            amp = images[k][layers[k][s]["amplitude"]].values
            if not np.all(np.isfinite(amp)):
                why[k] = f"{int(np.sum(~np.isfinite(amp)))} non-finite {s} amplitude pixels"
            elif np.all(np.isfinite(ph)):
                labels[(k, s)] = segment_domains(ph)
            if why[k] is None and labels.get((k, s)) is None:
                why[k] = (f"the {s} phase does not show two domains"
                          + ("" if np.all(np.isfinite(ph)) else " (non-finite pixels)"))
            if why[k] is not None:
                break
    skipped = []
    for k in range(n):
        if why[k] is not None:
            src = str(images[k].attrs.get("source") or images[k].attrs.get("name") or f"image {k}")
            skipped.append({"file": src, "reason": why[k]})
            warnings.warn(f"skipped {Path(src).name}: {why[k]}", DataWarning, stacklevel=2)
    keep = alive()
    if len(keep) < 2:
        reasons = "; ".join(f"{Path(d['file']).name}: {d['reason']}" for d in skipped[:3])
        more = f" (and {len(skipped) - 3} more)" if len(skipped) > 3 else ""
        raise AnalysisError(f"the D-ESBS needs images at 2 or more positions, {len(keep)} usable"
                            + (f"; skipped {reasons}{more}" if skipped else ""))
    kept = {(i, s): labels[(k, s)] for i, k in enumerate(keep) for s in scans}
    return [images[k] for k in keep], pos[keep], skipped, kept


def _table(pos: np.ndarray, scans: dict, attrs: dict) -> xr.Dataset:
    """The table layout from ``{scan: (s_A, s_B, se_A, se_B, amp_A, amp_B, C)}`` on ``pos``.

    Variables ``{scan}_a``, ``{scan}_b`` (signed means), ``{scan}_a_se``, ``{scan}_b_se``,
    ``{scan}_amp_a``, ``{scan}_amp_b``, ``contrast_{scan}`` (+ ``_se``), ``signal_{scan}`` =
    (|s_A|+|s_B|)/2, and ``contrast_average``/``signal_average`` (the mean of trace and retrace,
    or the one scan there is).
    """
    import xarray as xr

    out = {}
    for s, (a, b, sa, sb, ampa, ampb, c) in scans.items():
        out[f"{s}_a"], out[f"{s}_b"] = ("position", a), ("position", b)
        out[f"{s}_a_se"], out[f"{s}_b_se"] = ("position", sa), ("position", sb)
        out[f"{s}_amp_a"], out[f"{s}_amp_b"] = ("position", ampa), ("position", ampb)
        out[f"contrast_{s}"] = ("position", c)
        out[f"contrast_{s}_se"] = ("position", np.hypot(sa, sb))
        out[f"signal_{s}"] = ("position", 0.5 * (np.abs(a) + np.abs(b)))
    names = list(scans)
    if len(names) == 2:
        out["contrast_average"] = ("position", 0.5 * (out["contrast_trace"][1] + out["contrast_retrace"][1]))
        out["contrast_average_se"] = ("position", 0.5 * np.hypot(out["contrast_trace_se"][1],
                                                                 out["contrast_retrace_se"][1]))
        out["signal_average"] = ("position", 0.5 * (out["signal_trace"][1] + out["signal_retrace"][1]))
    else:
        s = names[0]
        out["contrast_average"] = out[f"contrast_{s}"]
        out["contrast_average_se"] = out[f"contrast_{s}_se"]
        out["signal_average"] = out[f"signal_{s}"]
    ds = xr.Dataset(out, coords={"position": ("position", pos, {"units": "um"})})
    ds.attrs.update(attrs)
    ds.attrs["scans"] = names
    return ds


def contrast_table(
    images: Sequence[xr.Dataset], positions_um: Sequence[float], *, mask: np.ndarray | None = None,
    projection: str = "axis", wall_margin_px: int = 2, to_pm: float | None = None,
    per_image_masks: bool = False, labels: dict | None = None,
) -> xr.Dataset:
    """Per-position domain means (signed, amplitude, se) and contrasts for trace and retrace.

    Layout of :func:`_table`, in pm when the images are in metres (``to_pm`` overrides the
    factor). Domain A is the one with the larger amplitude at the first position (trace).
    Segmentation (no ``mask``): the majority vote of the aligned phase labels of all images (the
    images cover one area, so a pixel keeps its domain while the electrostatic part changes sign —
    otherwise wall pixels would change sides and bias the means); ``per_image_masks=True``
    segments each image alone (for drifting scans). A user ``mask`` (True = domain A) replaces it.
    ``labels``: the images' domain labels ``{(image index, scan): bool image or None}`` when they
    are already known (:func:`screen_images` returns them), else segmented here.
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
            raise ParameterError(f"mask shape {mask.shape} differs from the image shape {shape}")
        masks = {(k, s): mask for k in range(len(images)) for s in scans}
        seg = "user mask"
    else:
        keys = [(k, s) for k in range(len(images)) for s in scans]
        if labels is None or any(key not in labels for key in keys):
            labels = domain_labels({(k, s): images[k][layers[k][s]["phase"]].values for k, s in keys})
        masks = consensus_masks({key: labels[key] for key in keys}, per_image=per_image_masks)
        seg = "phase (per image)" if per_image_masks else "phase (consensus of all images)"
    units = "pm"
    if to_pm is None:  # Asylum amplitude layers are in metres; anything larger is left as is
        a0 = np.nanmedian(np.abs(images[0][layers[0][scans[0]]["amplitude"]].values))
        to_pm, units = (1e12, "pm") if a0 < 1e-6 else (1.0, "a.u.")
    data = {}
    for s in scans:
        cols = np.full((6, len(images)), np.nan)
        for k, im in enumerate(images):
            a = im[layers[k][s]["amplitude"]].values
            p = im[layers[k][s]["phase"]].values
            if a.shape != shape:
                raise AnalysisError(f"image {k} has shape {a.shape}, expected {shape}")
            cols[:, k] = domain_means(a, p, masks[(k, s)], projection=projection,
                                      wall_margin_px=wall_margin_px)
        data[s] = cols * to_pm
    # domain A = larger amplitude at the first position of the first scan
    if data[scans[0]][4, 0] < data[scans[0]][5, 0]:
        for s in scans:
            data[s] = data[s][[1, 0, 3, 2, 5, 4]]
            if projection == "axis":
                data[s][:2] *= -1
    per_scan = {s: (*data[s], data[s][0] + data[s][1]) for s in scans}
    return _table(pos, per_scan, {"units": units, "segmentation": seg, "projection": projection})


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
        return next((cols[alias] for alias in _TABLE_COLS[key] if alias in cols), None)

    def numbers(name):
        return pd.to_numeric(df[name]).to_numpy(float)

    try:
        pos = numbers(pcol)
    except (ValueError, TypeError):
        raise DataFormatError("position column is not numeric", path) from None
    per_scan = {}
    for s in SCANS:
        ca, cb = col(f"{s}_a"), col(f"{s}_b")
        if ca is None or cb is None:
            continue
        try:
            a, b = numbers(ca), numbers(cb)
            sea, seb = (numbers(cols[c.lower() + "_se"]) if c.lower() + "_se" in cols
                        else np.full(a.size, np.nan) for c in (ca, cb))
        except (ValueError, TypeError):
            raise DataFormatError(f"{s} columns are not numeric", path) from None
        signed = bool(np.nanmin(np.concatenate([a, b])) < 0)
        per_scan[s] = (a, b, sea, seb, np.abs(a), np.abs(b), a + b if signed else a - b)
    if not per_scan:
        raise DataFormatError("table needs trace_a/trace_b (or _up/_down) columns", path)
    ds = _table(pos, per_scan, {"units": "pm", "segmentation": "table"}).sortby("position")
    for k in list(ds.data_vars):
        if k.endswith("_se") and np.all(np.isnan(ds[k].values)):
            ds = ds.drop_vars(k)
    return ds
