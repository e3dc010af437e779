"""The one place where the report meets the analyses it summarises.

Every call into :mod:`nullspot.experiment` (analyze-sweep, analyze-contrast, analyze-load, their
figures) and :mod:`nullspot.instrument` (fit-sweep) goes through a function of this module, which
hands back what the report needs as plain values. When one of those APIs changes, only this
module changes. Heavy modules are imported inside the functions.

Failures never escape: an analysis that raises is recorded as :class:`Outcome` ``error`` (with
the exception's one-line message) together with the :class:`~nullspot.experiment.DataWarning`
messages it raised on the way, so the report can list them.
"""

from __future__ import annotations

import math
import re
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

__all__ = ["Outcome", "SweepAnalysis", "analyse", "fit_model", "layout", "tune_curves", "tune_invols",
           "figure_png"]


@dataclass
class Outcome:
    """What one analysis call gave: its value, or the reason it failed, and its data warnings."""

    value: Any = None
    error: str | None = None
    warnings: list[str] = field(default_factory=list)


def _run(fn: Callable, *args, **kw) -> Outcome:
    from ..errors import NullspotError
    from ..experiment import DataWarning

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always", DataWarning)
        try:
            value, err = fn(*args, **kw), None
        except NullspotError as exc:
            value, err = None, str(exc)
        except Exception as exc:  # an analysis bug must not cost the user the whole report
            value, err = None, f"internal error in the analysis ({type(exc).__name__}: {exc})"
    msgs = list(dict.fromkeys(str(w.message) for w in rec if issubclass(w.category, DataWarning)))
    return Outcome(value, err, msgs)


@dataclass
class SweepAnalysis:
    """One load: the analyses' results (objects, for figures) and their JSON-like dicts."""

    label: str
    load_nn: float | None
    folder: Path
    sweep: Any = None  # experiment SweepResult
    sweep_json: dict | None = None  # = analyze-sweep --json
    sweep_error: str | None = None
    contrast: Any = None  # experiment DESBSResult
    contrast_json: dict | None = None  # = analyze-contrast --json (without "skipped")
    contrast_error: str | None = None
    contrast_units: str = "pm"
    f_cr_hz: float = math.nan
    f_cr_se_hz: float = math.nan
    q: float = math.nan
    q_se: float = math.nan
    skipped: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def _has(folder: Path, pattern: str) -> bool:
    return any(p.is_file() for p in folder.glob(pattern))


def layout(path: Path) -> str:
    """``run`` (sub-folders with tunes, or one folder holding several loads' tunes), ``sweep``
    (one folder of tunes, with or without images), ``images`` (only PFM images) or ``empty``."""
    from ..experiment.io import load_from_name
    from .errors import ReportError

    try:
        if any(p.is_dir() and _has(p, "*.txt") for p in path.iterdir()):
            return "run"
        tunes = [p for p in path.glob("*.txt") if p.is_file()]
    except OSError as exc:
        raise ReportError(f"PATH {path} cannot be read ({exc.strerror or exc})") from None
    if tunes:
        loads = {load_from_name(p.name) for p in tunes} - {None}
        return "run" if len(loads) > 1 else "sweep"
    return "images" if _has(path, "*.ibw") else "empty"


def _json(result) -> dict:
    """The analysis' ``to_dict`` as the CLI prints it with ``--json`` (NaN → None)."""
    from ..cli_kit import json_clean

    return json_clean(result.to_dict())


def _sweep_means(a: SweepAnalysis) -> None:
    from ..experiment.load import sweep_mean

    br = a.sweep.branches
    a.q, a.q_se = sweep_mean(br, "q_factor")
    if not math.isfinite(a.f_cr_hz):
        a.f_cr_hz, a.f_cr_se_hz = sweep_mean(br, "resonance_hz")


def _set_contrast(a: SweepAnalysis, ct) -> None:
    a.contrast, a.contrast_json = ct, _json(ct)
    a.contrast_units = str(ct.table.attrs.get("units", "pm"))


def _label(load_nn: float | None, folder: Path) -> str:
    return f"{load_nn:g} nN" if load_nn is not None and math.isfinite(load_nn) else folder.name


def _single(path: Path, with_tunes: bool) -> tuple[list[SweepAnalysis], list[str], list[dict]]:
    from ..experiment import analyze_contrast, analyze_sweep
    from ..experiment.io import find_log

    a = SweepAnalysis(label=path.name, load_nn=None, folder=path)
    if with_tunes:
        o = _run(analyze_sweep, [path])
        a.warnings += o.warnings
        if o.value is None:
            a.sweep_error = o.error
        else:
            a.sweep, a.sweep_json = o.value, _json(o.value)
            a.skipped += a.sweep.skipped
            ln = a.sweep.load_nn
            a.load_nn = ln if ln is not None and math.isfinite(ln) else None
            _sweep_means(a)
    if _has(path, "*.ibw"):
        o = _run(analyze_contrast, [path], log=find_log(path))
        a.warnings += o.warnings
        if o.value is None:
            a.contrast_error = o.error
        else:
            _set_contrast(a, o.value[0])
            a.skipped += o.value[1]
    elif with_tunes:
        a.contrast_error = "no PFM images (.ibw) in the folder: the D-ESBS is not measured"
    a.label = _label(a.load_nn, path)
    return [a], [], []


def _series(path: Path) -> tuple[list[SweepAnalysis], list[str], list[dict], Any]:
    from ..experiment import analyze_load

    o = _run(analyze_load, path)
    if o.value is None:
        return [], o.warnings + [f"load series: {o.error}"], [], None
    series = o.value
    out = []
    for k, load in enumerate(series.loads_nn):
        folder = Path(series.folders[k])
        a = SweepAnalysis(label=_label(float(load), folder), load_nn=float(load), folder=folder,
                          f_cr_hz=float(series.f_cr_hz[k]), f_cr_se_hz=float(series.f_cr_se_hz[k]))
        sw, ct = series.sweeps[k], series.contrasts[k]
        if sw is not None:
            a.sweep, a.sweep_json = sw, _json(sw)
            _sweep_means(a)
        if ct is not None:
            _set_contrast(a, ct)
        out.append(a)
    # analyze_load reports a load's failed analysis as a skipped "file" = the load folder
    rest = []
    for s in series.skipped:
        kind, _, why = str(s.get("reason", "")).partition(":")
        owner = next((a for a in out if str(a.folder) == str(s.get("file"))), None)
        if owner is not None and kind in ("sweep", "contrast"):
            setattr(owner, f"{kind}_error", why.strip())
        else:
            rest.append(s)
    for a in out:
        if a.contrast is None and a.contrast_error is None and a.sweep is not None:
            a.contrast_error = "no PFM images (.ibw) for this load: the D-ESBS is not measured"
    return out, o.warnings, rest, series


def analyse(path: Path) -> dict:
    """Run the analyses that apply to ``path`` (see :func:`layout`).

    Returns ``{"layout", "loads": [SweepAnalysis], "warnings": [str], "skipped": [dict],
    "series": LoadSeries | None}``; ``loads`` is empty when nothing could be analysed.
    """
    kind = layout(path)
    series = None
    if kind == "run":
        loads, warns, skipped, series = _series(path)
    elif kind in ("sweep", "images"):
        loads, warns, skipped = _single(path, kind == "sweep")
    else:
        loads, warns, skipped = [], [], []
    return {"layout": kind, "loads": loads, "warnings": warns, "skipped": skipped, "series": series}


# --------------------------------------------------------------------------------------------
# per-position details


def tune_invols(sweep) -> list[float]:
    """InvOLS (m/V) of every position of a sweep, from the notes of its tune files (NaN where a
    note has none), in the order of the sweep's positions: as the analysis read them
    (spectrogram attribute ``note_invols_m_per_v``), the files are not read again."""
    return [float(v) for v in sweep.spectrogram.attrs.get("note_invols_m_per_v", [])]


def tune_curves(sweep) -> list[dict]:
    """Data and fitted DHO model (the f0, Q analyze-sweep used) of every tune of a sweep.

    Each item: ``position_um, frequency_hz, amplitude, phase_deg, model_amplitude,
    model_phase_deg, resonance_hz, antiresonance_hz, valid, units``.
    """
    import numpy as np

    from ..dho import fit_damped_oscillator

    spec, br = sweep.spectrogram, sweep.branches
    f = spec["frequency"].values
    conj = "rises" in str(br.attrs.get("phase_convention", ""))
    units = spec["amplitude"].attrs.get("units", "")
    out = []
    for k, p in enumerate(spec["position"].values):
        amp, ph = spec["amplitude"].values[k], spec["phase"].values[k]
        m_amp = m_ph = None
        f0, q = float(br["model_hz"].values[k]), float(br["model_q"].values[k])
        if math.isfinite(f0) and math.isfinite(q):
            try:
                model = fit_damped_oscillator(f, spec["response"].values[k], f0=f0, q=q, fixed=True,
                                              conjugate=conj).model(f)
                m_amp = np.abs(model)
                m_ph = np.degrees(np.unwrap(np.angle(model)))
                m_ph += 360.0 * np.round((np.nanmedian(ph) - np.nanmedian(m_ph)) / 360.0)
                # phase is defined modulo 360°: show each sample on the model's branch, so that an
                # unwrapping slip of the data at the antiresonance does not look like a phase jump
                ph = m_ph + (ph - m_ph + 180.0) % 360.0 - 180.0
            except Exception:  # the figure then shows the data alone
                m_amp = m_ph = None
        out.append({"position_um": float(p), "frequency_hz": f, "amplitude": amp, "phase_deg": ph,
                    "model_amplitude": m_amp, "model_phase_deg": m_ph,
                    "resonance_hz": float(br["resonance_hz"].values[k]),
                    "antiresonance_hz": float(br["antiresonance_hz"].values[k]),
                    "valid": bool(br["resonance_valid"].values[k]), "units": units})
    return out


def branch_table(sweep) -> list[dict]:
    """Per-position resonance, Q, antiresonance and resonant amplitude (with standard errors)."""
    br = sweep.branches

    def v(name, k):
        x = float(br[name].values[k])
        return x if math.isfinite(x) else None

    return [{"position_um": float(p),
             "resonance_hz": v("resonance_hz", k), "resonance_se_hz": v("resonance_hz_se", k),
             "q": v("q_factor", k), "q_se": v("q_factor_se", k),
             "antiresonance_hz": v("antiresonance_hz", k), "antiresonance_se_hz": v("antiresonance_hz_se", k),
             "antiresonance_status": str(br["antiresonance_status"].values[k]),
             "amplitude": v("resonant_amplitude", k), "amplitude_se": v("resonant_amplitude_se", k),
             "amplitude_units": br["resonant_amplitude"].attrs.get("units", ""),
             "valid": bool(br["resonance_valid"].values[k]), "fixed": bool(br["resonance_fixed"].values[k])}
            for k, p in enumerate(br["position"].values)]


# --------------------------------------------------------------------------------------------
# fit-sweep


def fit_model(a: SweepAnalysis, probe, *, detection: str, spot_um: float) -> dict:
    """fit-sweep on a load's spectrogram. Returns fit-sweep's JSON keys (``ok``, ``reasons``,
    ``f_cr_hz``, ``q``, ``chi2_reduced``, ``k_star_n_per_m``, ``d_ns_um``/``d_esbs_um`` with
    ``*_ci_um``, …) and ``_object`` (the fit, for its figure)."""
    from ..cli_kit import json_clean
    from ..instrument.fit import fit_sweep

    o = _run(fit_sweep, a.sweep.spectrogram, probe, detection=detection, spot_diameter_um=spot_um)
    if o.value is None:
        return {"ok": False, "reasons": [o.error], "_object": None}
    d = json_clean(o.value.to_dict())
    d.setdefault("reasons", [])
    d["_object"] = o.value
    return d


def fit_figure(fit: dict, a: SweepAnalysis, path: Path) -> bool:
    """Model-over-data figure of a successful fit, drawn by fit-sweep's own plotting (``--png``)
    when this version of the package has it; False when it has none."""
    try:
        from ..instrument.fit import plot_fit  # type: ignore[attr-defined]
    except ImportError:
        return False
    plot_fit(fit["_object"], a.sweep.spectrogram, path)
    return True


# --------------------------------------------------------------------------------------------
# figures of the analyses (their own plotting functions)


def figure_png(kind: str, *args, **kw) -> bytes | None:
    """PNG bytes of one of the analyses' figures: ``sweep`` (spectrogram, branches, D-NS),
    ``contrast`` (domain contrast and D-ESBS), ``load`` (versus load), ``fit`` (model over data).
    None when the figure cannot be drawn (e.g. ``fit`` without a plotting function)."""
    from ..experiment import figures as ef

    with tempfile.TemporaryDirectory(prefix="nullspot-report-") as tmp:
        out = Path(tmp) / "figure.png"
        if kind == "sweep":
            ef.plot_sweep(*args, out, **kw)
        elif kind == "contrast":
            ef.plot_contrast(*args, out, **kw)
        elif kind == "load":
            ef.plot_load(*args, out, **kw)
        elif kind == "fit":
            if not fit_figure(*args, out):
                return None
        else:  # pragma: no cover - programming error
            raise ValueError(kind)
        return out.read_bytes()


def file_label(path: str | Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it (for warnings that name files)."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(root.resolve()))
    except ValueError:
        return p.name


def strip_location(msg: str) -> str:
    """A warning text without the analyses' ``skipped NAME:`` prefix (the file is named apart)."""
    return re.sub(r"^skipped [^:]+: ", "", msg)
