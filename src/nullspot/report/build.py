"""Collect a run's results into what the report shows: the answer per load, figures, the
per-position table, warnings and provenance — all as plain, already formatted values.

Positions are in the coordinate of the run (the log's ``position_x_um``, else the ``_X<nm>_`` of
the file names), in µm to 0.01 µm. Intervals are the 95 % intervals the analyses report; where an
analysis reports a standard error σ instead (f_CR, Q, contrast gradient) the interval is ±1.96 σ.
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Optional

from . import adapter
from .errors import ReportError
from .figures import amplitude_units

__all__ = ["Report", "build_report", "rules"]

Z95 = 1.959963984540054

#: detection → (letter of the operating points, detector, name of the technique)
DETECTION = {"displacement": ("D", "displacement", "interferometric (IDS) PFM"),
             "slope": ("S", "slope", "optical-beam-deflection (OBD) PFM")}


def rules(detection: str = "displacement") -> dict[str, str]:
    """The rules that give the recommended laser positions (shown on the page)."""
    x, what, technique = DETECTION.get(detection, DETECTION["displacement"])
    return {
        "off_resonance": (
            f"Off-resonance (quasistatic) work: park the laser at the {x}-ESBS of the trace–retrace average, "
            f"the detection position where the {what} response to the distributed (body) electrostatic force "
            "vanishes while the piezoresponse stays finite (the paper's Table 1: the valid operating point for "
            f"{technique}). Averaging trace and retrace cancels the friction offset that moves them apart. The "
            "contrast gradient there is the error per µm of misplacement. An ESBS extrapolated beyond the measured "
            "positions is not recommended: extend the sweep across it first."),
        "resonance": (
            "Resonance work: at contact resonance the piezoelectric and the electrostatic drive excite the same "
            f"mode, so no detection position rejects the electrostatic part, and the {x}-NS is where every "
            "response vanishes (Table 1: not a measurement position). The recommendation is the measured position "
            "with the largest fitted resonant amplitude |R| among those where the resonance was resolved: the "
            "strongest resonance, with the best-determined frequency and Q."),
    }


@dataclass
class Report:
    """Everything the template shows; ``summary`` is what ``nullspot report --json`` prints."""

    title: str
    source: str
    layout: str
    generated: str
    version: str
    loads: list[dict]
    answer_rows: list[dict]
    figures: list[dict]
    positions: list[dict]
    warnings: list[dict]
    provenance: dict
    summary: dict
    scope: str = ""
    rules: dict = field(default_factory=rules)
    build_seconds: float = 0.0


# --------------------------------------------------------------------------------------------
# formatting


def _finite(v) -> bool:
    return v is not None and isinstance(v, (int, float)) and math.isfinite(v)


def _digits(half_width: Optional[float], lo: int, hi: int) -> int:
    """Decimals that resolve an interval's half width to about two significant digits."""
    if not _finite(half_width) or half_width <= 0:
        return lo
    return int(min(max(1 - math.floor(math.log10(half_width)), lo), hi))


def _cell(key: str, value, ci=None, *, digits: int | None = None, scale: float = 1.0, lo_d: int = 0,
          hi_d: int = 4, flag: str | None = None, note: str | None = None, signed: bool = False) -> dict:
    """One value of the answer table: text, interval text and the raw value (for checks)."""
    if not _finite(value):
        return {"key": key, "text": "—", "ci": "", "value": None, "flag": None, "note": note}
    ok_ci = ci is not None and len(ci) == 2 and all(_finite(c) for c in ci)
    if digits is None:
        digits = _digits(0.5 * abs(ci[1] - ci[0]) * scale if ok_ci else None, lo_d, hi_d)
    fmt = f"{'+' if signed else ''}.{digits}f"
    text = format(value * scale, fmt)
    ci_text = f"[{format(ci[0] * scale, fmt)}, {format(ci[1] * scale, fmt)}]" if ok_ci else ""
    return {"key": key, "text": text, "ci": ci_text, "value": float(value),
            "lo": float(ci[0]) if ok_ci else None, "hi": float(ci[1]) if ok_ci else None,
            "flag": flag, "note": note}


def _pm(v: Optional[float], se: Optional[float]):
    return None if not (_finite(v) and _finite(se)) else [v - Z95 * se, v + Z95 * se]


def _se_of(ci) -> Optional[float]:
    if ci is None or not all(_finite(c) for c in ci):
        return None
    return abs(ci[1] - ci[0]) / (2 * Z95)


def _uri(png: Optional[bytes]) -> Optional[str]:
    return None if png is None else "data:image/png;base64," + base64.b64encode(png).decode("ascii")


# --------------------------------------------------------------------------------------------
# the answer


_EXTRAP = "extrapolated beyond the measured positions"


def _answer(a: adapter.SweepAnalysis) -> dict:
    """The answer cells of one load (keyed by quantity) and the recommendation values."""
    c: dict[str, dict] = {}
    s, k = a.sweep_json or {}, a.contrast_json or {}
    dns, dns_ci = s.get("d_ns_um"), s.get("d_ns_ci_um")
    dns_out = bool(s) and dns is not None and not s.get("d_ns_inside_span", True)
    note = None
    if s.get("d_ns_method") and s["d_ns_method"] != "signed resonant response":
        note = f"from the {s['d_ns_method']} (no zero of the signed resonant response)"
    c["d_ns_um"] = _cell("d_ns_um", dns, dns_ci, digits=2, flag="extrapolated" if dns_out else None,
                         note=_EXTRAP if dns_out else note)
    e = k.get("d_esbs_um") or {}
    for scan in ("trace", "retrace", "average"):
        v = e.get(scan)
        out = v is not None and not e.get(f"{scan}_inside_span", True)
        c[f"d_esbs_{scan}_um"] = _cell(f"d_esbs_{scan}_um", v, e.get(f"{scan}_ci_um"), digits=2,
                                       flag="extrapolated" if out else None, note=_EXTRAP if out else None)
    avg = e.get("average")
    if _finite(avg) and _finite(dns):
        se = [_se_of(dns_ci), _se_of(e.get("average_ci_um"))]
        sep_se = math.hypot(*se) if all(v is not None for v in se) else None
        out = bool(c["d_esbs_average_um"]["flag"] or c["d_ns_um"]["flag"])
        c["separation_um"] = _cell("separation_um", avg - dns, _pm(avg - dns, sep_se), digits=2, signed=True,
                                   flag="extrapolated" if out else None,
                                   note="uses an extrapolated value" if out else None)
    else:
        c["separation_um"] = _cell("separation_um", None)
    c["f_cr_hz"] = _cell("f_cr_hz", a.f_cr_hz, _pm(a.f_cr_hz, a.f_cr_se_hz), scale=1e-3, lo_d=2, hi_d=5)
    c["q"] = _cell("q", a.q, _pm(a.q, a.q_se), lo_d=0, hi_d=2)
    per = (k.get("per_scan") or {}).get("average") or {}
    g, gse, sig = per.get("gradient_pm_per_um"), per.get("gradient_se_pm_per_um"), per.get("signal_pm")
    gci = _pm(g, gse)
    unit = a.contrast_units
    c["gradient_pm_per_um"] = _cell("gradient_pm_per_um", g, gci, lo_d=2, hi_d=5, signed=True,
                                    note=None if unit == "pm" else f"contrast in {unit} (images not in metres)")
    pct = per.get("gradient_pct_per_um")
    pct_ci = [100 * x / sig for x in gci] if gci is not None and _finite(sig) and sig > 0 else None
    c["gradient_pct_per_um"] = _cell("gradient_pct_per_um", pct, pct_ci, lo_d=1, hi_d=4, signed=True,
                                     note="interval from the gradient's; the signal's uncertainty is not included"
                                     if _finite(pct) else None)
    c["spot_variation_pct"] = _cell("spot_variation_pct", per.get("spot_variation_pct"), lo_d=1, digits=1)
    # recommendations
    if _finite(avg):
        flag = c["d_esbs_average_um"]["flag"]
        c["recommend_off_resonance_um"] = _cell(
            "recommend_off_resonance_um", avg, e.get("average_ci_um"), digits=2,
            flag="not recommended" if flag else None,
            note="the ESBS is extrapolated: extend the sweep across it before parking there" if flag else
            "the ESBS of the trace–retrace average")
    else:
        why = a.contrast_error or "no ESBS found"
        c["recommend_off_resonance_um"] = _cell("recommend_off_resonance_um", None, note=why)
    c["recommend_resonance_um"] = _resonance_choice(a)
    return c


def _resonance_choice(a: adapter.SweepAnalysis) -> dict:
    if a.sweep is None:
        return _cell("recommend_resonance_um", None, note=a.sweep_error)
    rows = [r for r in adapter.branch_table(a.sweep) if r["valid"] and _finite(r["amplitude"])]
    if not rows:
        return _cell("recommend_resonance_um", None, note="no position with a resolved resonance")
    best = max(rows, key=lambda r: r["amplitude"])
    unit, fac = amplitude_units(best["amplitude_units"])
    note = f"largest resonant amplitude, {best['amplitude'] * fac:.3g} {unit}"
    measured = [float(v) for v in a.sweep.branches["position"].values]
    if best["position_um"] in (min(measured), max(measured)):
        note += "; at the edge of the sweep, so the amplitude may grow further beyond it"
    return _cell("recommend_resonance_um", best["position_um"], digits=2, note=note)


ANSWER_ROWS = [
    ("d_ns_um", "D-NS", "µm", "displacement null spot: where the resonant response vanishes (analyze-sweep)"),
    ("d_esbs_trace_um", "D-ESBS trace", "µm", "zero of the trace domain contrast (analyze-contrast)"),
    ("d_esbs_retrace_um", "D-ESBS retrace", "µm", "zero of the retrace domain contrast"),
    ("d_esbs_average_um", "D-ESBS average", "µm", "zero of the trace–retrace average contrast"),
    ("separation_um", "Separation D-ESBS − D-NS", "µm", "average D-ESBS minus D-NS along the stage axis"),
    ("f_cr_hz", "Contact resonance f_CR", "kHz", "pole |f*| of one oscillator fitted to every tune of the sweep"),
    ("q", "Quality factor Q", "", "Q of the same shared oscillator"),
    ("gradient_pm_per_um", "Contrast gradient at the D-ESBS", "pm/µm",
     "slope of the average domain contrast at the D-ESBS: piezoresponse error per µm of misplacement"),
    ("gradient_pct_per_um", "Contrast gradient at the D-ESBS", "%/µm", "the gradient relative to the local signal"),
    ("spot_variation_pct", "Contrast variation over the laser spot", "%", "across the spot diameter, centred on the D-ESBS"),
    ("recommend_resonance_um", "Laser position for resonance work", "µm", "rule below"),
    ("recommend_off_resonance_um", "Laser position for off-resonance work", "µm", "rule below"),
]


# --------------------------------------------------------------------------------------------
# per position


def _positions(a: adapter.SweepAnalysis, tune_pngs: list[bytes]) -> dict:
    rows = adapter.branch_table(a.sweep)
    inv = adapter.tune_invols(a.sweep)
    unit, fac = amplitude_units(rows[0]["amplitude_units"] if rows else "")
    dns = (a.sweep_json or {}).get("d_ns_um")
    default = min(range(len(rows)), key=lambda i: abs(rows[i]["position_um"] - dns)) if _finite(dns) and rows else 0
    out = []
    for i, r in enumerate(rows):
        fr, fa, q, qse = r["resonance_hz"], r["antiresonance_hz"], r["q"], r["q_se"]
        qd = _digits(qse, 0, 2)
        out.append({
            "index": i, "position": f"{r['position_um']:.2f}",
            "resonance": "—" if fr is None else f"{fr / 1e3:.3f}",
            "resonance_se": "" if r["resonance_se_hz"] is None else f"± {r['resonance_se_hz']:.1f} Hz",
            "q": "—" if q is None else f"{q:.{qd}f}",
            "q_se": "" if qse is None else f"± {qse:.{qd}f}",
            "antiresonance": r["antiresonance_status"] if fa is None else f"{fa / 1e3:.3f}",
            "antiresonance_found": fa is not None,
            "amplitude": "—" if r["amplitude"] is None else f"{r['amplitude'] * fac:#.3g}".rstrip("."),
            "amplitude_se": "" if r["amplitude_se"] is None else f"± {_plain(r['amplitude_se'] * fac)}",
            "invols": "—" if i >= len(inv) or not math.isfinite(inv[i]) else f"{inv[i] * 1e9:.1f}",
            "fixed": r["fixed"], "valid": r["valid"],
            "uri": _uri(tune_pngs[i]) if i < len(tune_pngs) else None,
        })
    return {"label": a.label, "key": _slug(a.label), "rows": out, "amplitude_unit": unit, "default": default}


def _plain(v: float) -> str:
    """One significant digit, never in exponent notation (0.00005, 3, 200)."""
    import numpy as np

    return np.format_float_positional(v, precision=1, unique=False, fractional=False, trim="-")


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in text).strip("-").lower() or "load"


# --------------------------------------------------------------------------------------------
# warnings


def _warnings(root: Path, found: dict, fits: dict[str, dict]) -> list[dict]:
    out: list[dict] = []

    def add(kind, message, load="", file=""):
        item = {"kind": kind, "load": load, "file": file, "message": message}
        if item not in out:
            out.append(item)

    def skipped(items, load=""):
        for s in items:
            add("skipped file", adapter.strip_location(str(s.get("reason", ""))), load,
                adapter.file_label(s.get("file", ""), root))

    skipped(found["skipped"])
    for w in found["warnings"]:
        if not w.startswith("skipped "):  # those are listed with their file
            add("data", w)
    for a in found["loads"]:
        L = a.label
        skipped(a.skipped, L)
        for w in a.warnings:
            if not w.startswith("skipped "):
                add("data", w, L)
        if a.sweep_error:
            add("analysis failed", f"tunes not analysed: {a.sweep_error}", L, adapter.file_label(a.folder, root))
        if a.contrast_error:
            kind = "not measured" if a.contrast_error.startswith("no PFM images") else "analysis failed"
            add(kind, a.contrast_error if kind == "not measured" else f"PFM images not analysed: {a.contrast_error}",
                L, adapter.file_label(a.folder, root))
        s, k = a.sweep_json or {}, a.contrast_json or {}
        if s and s.get("d_ns_um") is not None and not s.get("d_ns_inside_span", True):
            add("extrapolated", f"D-NS {s['d_ns_um']:.2f} µm lies outside the measured positions "
                                f"({min(s['positions_um']):.2f}–{max(s['positions_um']):.2f} µm): extrapolated", L)
        elif s and s.get("d_ns_um") is None:
            add("analysis failed", "no D-NS found: "
                + (s.get("d_ns_signed_response") or {}).get("note", "the signed response has no zero"), L)
        for n in s.get("notes", []):
            if "outside the measured span" not in n:
                add("note", f"D-NS: {n}", L)
        if s:
            fixed = [p for p, v in zip(s["positions_um"], s["resonance_hz"]) if v is None]
            if fixed:
                add("note", "resonance not resolved at " + ", ".join(f"{p:.2f}" for p in fixed)
                    + " µm (resonant amplitude too small against the noise to fit f0 and Q): "
                      "f0 and Q there taken from the neighbours", L)
            absent = [p for p, st in zip(s["positions_um"], s.get("antiresonance_status", [])) if st != "found"]
            if absent:
                add("note", f"no antiresonance at {len(absent)} of {len(s['positions_um'])} positions "
                            "(see the per-position table)", L)
        e = k.get("d_esbs_um") or {}
        for scan in ("trace", "retrace", "average"):
            if e.get(scan) is not None and not e.get(f"{scan}_inside_span", True):
                add("extrapolated", f"D-ESBS {scan} {e[scan]:.2f} µm lies outside the imaged positions: extrapolated", L)
        for n in k.get("notes", []):
            if "extrapolated" not in n:
                add("note", f"D-ESBS: {n}", L)
        fit = fits.get(L)
        if fit is not None and not fit.get("ok"):
            add("fit failed", "fit-sweep: " + ("; ".join(r for r in fit.get("reasons", []) if r) or "no reason given"), L)
        elif fit is not None and fit.get("figure") is None:
            add("note", "fit-sweep succeeded but this version of it draws no model-over-data figure")
    order = {"analysis failed": 0, "fit failed": 1, "skipped file": 2, "extrapolated": 3, "data": 4,
             "not measured": 5, "note": 6}
    out.sort(key=lambda w: order.get(w["kind"], 9))
    return out


# --------------------------------------------------------------------------------------------
# provenance


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)  # pragma: no cover


def _inputs(root: Path, exclude: set[Path]) -> list[dict]:
    files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
    out = []
    for p in files:
        if p.resolve() in exclude or any(part.startswith(".") for part in p.relative_to(root).parts):
            continue
        try:
            st = p.stat()
            digest = hashlib.sha256(p.read_bytes()).hexdigest()[:16]
        except OSError as exc:
            out.append({"path": str(p.relative_to(root)), "size": "—", "modified": "—",
                        "sha256": f"unreadable ({exc.strerror or exc})"})
            continue
        out.append({"path": str(p.relative_to(root)), "size": _size(st.st_size),
                    "modified": datetime.fromtimestamp(st.st_mtime).isoformat(sep=" ", timespec="seconds"),
                    "sha256": digest})
    return out


def _truth_doc(root: Path) -> dict:
    """The run's ``truth.json`` (the virtual instrument's), read once; ``{}`` when there is none
    or it cannot be read."""
    try:
        doc = json.loads((root / "truth.json").read_text())
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def _truth(doc: dict) -> list[dict]:
    """The truth table of the provenance: one row per load of ``truth.json`` (:func:`_truth_doc`)."""
    try:
        rows = []
        for t in doc.get("per_load", []):
            es = t.get("esbs_um") or {}
            fcr = t.get("f_cr_pole_hz", t.get("f_cr_hz"))  # the pole, as the measured f_CR above (older runs: the peak)
            rows.append({"load": f"{t['load_nN']:g} nN",
                         "ns": "—" if t.get("ns_um") is None else f"{t['ns_um']:.2f}",
                         "esbs": "—" if es.get("average") is None else f"{es['average']:.2f}",
                         "f_cr": "—" if fcr is None else f"{fcr / 1e3:.3f}"})
        return rows
    except (ValueError, KeyError, TypeError, AttributeError):
        return []


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("nullspot")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown"


def detection_of(truth: dict) -> str:
    """Detection of the run: the virtual instrument's truth.json (:func:`_truth_doc`) says it; else
    displacement."""
    from ..instrument.detection import DETECTIONS

    d = truth.get("detection")
    return d if isinstance(d, str) and d in DETECTIONS else "displacement"


# --------------------------------------------------------------------------------------------


class _Steps:
    def __init__(self, total: int, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc="report", unit="step", leave=False)

    def __call__(self, what: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(what)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def build_report(path: str | Path, *, probe=None, detection: str | None = None, spot_um: float = 4.0,
                 fit: bool = True, command: str | None = None, exclude: tuple[Path, ...] = (),
                 progress: bool = False) -> Report:
    """Analyse a run folder or a sweep folder and collect the report's content.

    ``probe`` (default the built-in Multi75E-G) and ``detection`` (default: from the run's
    ``truth.json``, else displacement) are those fit-sweep uses. Raises :class:`ReportError`
    when nothing at ``path`` could be analysed.
    """
    from .figures import tune_pngs

    t0 = time.perf_counter()
    root = Path(path)
    if not root.exists():
        raise ReportError(f"PATH {root} does not exist")
    if not root.is_dir():
        raise ReportError(f"PATH {root} is not a folder: give a run folder or a sweep folder")
    if probe is None:
        from ..probe import preset

        probe = preset("multi75e-g")
    truth = _truth_doc(root)
    detection = detection or detection_of(truth)
    found = adapter.analyse(root)
    loads: list[adapter.SweepAnalysis] = found["loads"]
    if not any(a.sweep is not None or a.contrast is not None for a in loads):
        reasons = [a.sweep_error or a.contrast_error for a in loads if a.sweep_error or a.contrast_error]
        reasons += [f"{adapter.file_label(s['file'], root)}: {s['reason']}" for s in found["skipped"]]
        reasons += found["warnings"]
        why = "; ".join(dict.fromkeys(r for r in reasons if r)) or {
            "empty": "no tune files (*.txt) or PFM images (*.ibw) in it"}.get(found["layout"], "nothing found")
        raise ReportError(f"nothing in {root} could be analysed: {why}")
    steps = _Steps(2 * len(loads) + 2, progress)
    try:
        fits: dict[str, dict] = {}
        figures = {"sweep": [], "contrast": [], "load": [], "fit": []}
        positions = []
        for a in loads:
            if a.sweep is not None:
                figures["sweep"].append({"label": a.label, "uri": _uri(adapter.figure_png(
                    "sweep", a.sweep, title=f"Resonance spectrogram — {a.label}"))})
            if a.contrast is not None:
                figures["contrast"].append({"label": a.label, "uri": _uri(adapter.figure_png(
                    "contrast", a.contrast, title=f"Domain contrast and D-ESBS — {a.label}"))})
            if a.sweep is not None:
                positions.append(_positions(a, tune_pngs(adapter.tune_curves(a.sweep), a.label)))
            steps(f"figures {a.label}")
            if fit and a.sweep is not None:
                d = adapter.fit_model(a, probe, detection=detection, spot_um=spot_um)
                d["figure"] = _uri(adapter.figure_png("fit", d, a)) if d.get("ok") else None
                fits[a.label] = d
                if d["figure"]:
                    figures["fit"].append({"label": a.label, "uri": d["figure"]})
            steps(f"fit {a.label}")
        series = found["series"]
        n_sweeps = sum(a.sweep is not None for a in loads)
        if series is not None and n_sweeps >= 2:
            figures["load"].append({"label": "All loads", "uri": _uri(adapter.figure_png("load", series))})
        steps("load figure")
        cells = [_answer(a) for a in loads]
        x = DETECTION.get(detection, DETECTION["displacement"])[0]
        answer_rows = [{"key": key, "label": label.replace("D-", f"{x}-"), "unit": unit, "help": help_,
                        "cells": [c[key] for c in cells]} for key, label, unit, help_ in ANSWER_ROWS]
        warnings_ = _warnings(root, found, fits)
        exclude_set = {Path(p).resolve() for p in exclude}
        provenance = {
            "version": _version(), "command": command or "(Python API: nullspot.report.build_report)",
            "source": str(root.resolve()), "layout": found["layout"],
            "probe_name": probe.name, "probe": [(k, v) for k, v in probe.to_lab_units().items() if k != "name"],
            "detection": detection, "spot_um": spot_um, "fit": fit,
            "inputs": _inputs(root, exclude_set), "truth": _truth(truth),
        }
        steps("provenance")
    finally:
        steps.close()
    summary = _summary(loads, cells, fits, warnings_, found["layout"])
    load_info = [{"label": a.label, "folder": adapter.file_label(a.folder, root) if a.folder != root else ".",
                  "n_positions": (a.sweep_json or {}).get("n_positions"),
                  "span": _span(a)} for a in loads]
    fit_rows = [_fit_row(label, d) for label, d in fits.items()]
    figure_sections = [
        {"key": "spectrogram", "title": "Resonance spectrogram, branches and D-NS", "items": figures["sweep"],
         "caption": "Amplitude of every tune versus detection position (colour, log scale); white circles: "
                    "resonance from the complex DHO fit of each tune, pink crosses: antiresonance; red dotted "
                    "line and band: D-NS and its 95 % interval. Lower panel: the signed resonant peak whose "
                    "zero is the D-NS.",
         "empty": "No tunes could be analysed."},
        {"key": "contrast", "title": "Domain contrast and D-ESBS", "items": figures["contrast"],
         "caption": "Contrast between the two PPLN domain orientations (trace, retrace bars; average line) "
                    "versus detection position; its zero is the D-ESBS. Lower panel: domain-averaged amplitude "
                    "of each domain.",
         "empty": "No PFM images: the D-ESBS was not measured."},
        {"key": "load", "title": "f_CR, D-NS and D-ESBS versus load", "items": figures["load"],
         "caption": "Operating points (with 95 % intervals), contact resonance with the onset of its "
                    "saturation, and domain amplitude per load.",
         "empty": "Only one load was analysed: there is no load dependence to show."},
        {"key": "fit", "title": "Beam model over the data (fit-sweep)", "items": figures["fit"],
         "caption": "The fitted beam model's amplitude and phase over the measured tunes.",
         "empty": "No model-over-data figure: " + (
             "the fit was switched off (--no-fit)." if not fit else
             "no fit succeeded (reasons under Warnings)." if not any(d.get("ok") for d in fits.values()) else
             "this version of fit-sweep draws none.")},
    ]
    rep = Report(
        title=f"nullspot report — {root.resolve().name}", source=str(root.resolve()), layout=found["layout"],
        generated=datetime.now().astimezone().isoformat(sep=" ", timespec="seconds"), version=provenance["version"],
        loads=load_info, answer_rows=answer_rows, figures=figure_sections, positions=positions,
        warnings=warnings_, provenance={**provenance, "fits": fit_rows}, summary=summary, rules=rules(detection),
        scope=_scope(load_info))
    rep.build_seconds = time.perf_counter() - t0
    rep.summary["build_seconds"] = round(rep.build_seconds, 2)
    return rep


def _scope(loads: list[dict]) -> str:
    """``4 loads (250, 750, 1250, 1750 nN) × 30 positions (0.00–29.00 µm)`` or one entry per load."""
    n = len(loads)
    head = f"{n} load{'s' if n != 1 else ''}"
    same = {(L["n_positions"], L["span"]) for L in loads}
    if len(same) == 1:
        (count, span), = same
        names = ", ".join(L["label"] for L in loads)
        return f"{head} ({names})" + (f" × {count} positions ({span})" if count else "")
    return f"{head} (" + "; ".join(f"{L['label']}: {L['n_positions'] or 0} positions, {L['span']}" for L in loads) + ")"


def _span(a: adapter.SweepAnalysis) -> str:
    p = (a.sweep_json or {}).get("positions_um") or (a.contrast_json or {}).get("positions_um") or []
    return f"{min(p):.2f}–{max(p):.2f} µm" if p else "—"


def _fit_row(label: str, d: dict) -> dict:
    def f(key, scale=1.0, fmt=".2f"):
        v = d.get(key)
        return "—" if not _finite(v) else format(v * scale, fmt)

    def ci(key):
        v = d.get(key)
        return "" if not v or not all(_finite(x) for x in v) else f"[{v[0]:.2f}, {v[1]:.2f}]"

    return {"label": label, "ok": bool(d.get("ok")), "reasons": d.get("reasons", []),
            "f_cr": f("f_cr_hz", 1e-3, ".3f"), "q": f("q", 1.0, ".0f"), "chi2": f("chi2_reduced", 1.0, ".3g"),
            "k_star": f("k_star_n_per_m", 1.0, ".4g"), "d_ns": f("d_ns_um"), "d_ns_ci": ci("d_ns_ci_um"),
            "d_esbs": f("d_esbs_um"), "d_esbs_ci": ci("d_esbs_ci_um")}


def _ci_key(key: str) -> str:
    """``d_ns_um`` → ``d_ns_ci_um``, ``f_cr_hz`` → ``f_cr_ci_hz``, ``q`` → ``q_ci`` (the package's JSON style)."""
    for unit in ("_pm_per_um", "_pct_per_um", "_um", "_hz"):
        if key.endswith(unit):
            return key[: -len(unit)] + "_ci" + unit
    return key + "_ci"


def _summary(loads, cells, fits, warnings_, layout) -> dict:
    out = []
    for a, c in zip(loads, cells):
        row: dict[str, Any] = {"label": a.label, "load_nN": a.load_nn}
        for key, cell in c.items():
            row[key] = cell["value"]
            if cell.get("lo") is not None:
                row[_ci_key(key)] = [cell["lo"], cell["hi"]]
            if cell.get("flag"):
                row[f"{key}_flag"] = cell["flag"]
        fit = fits.get(a.label)
        row["fit_ok"] = None if fit is None else bool(fit.get("ok"))
        out.append(row)
    return {"layout": layout, "loads": out, "warnings": len(warnings_),
            "warning_kinds": sorted({w["kind"] for w in warnings_})}
