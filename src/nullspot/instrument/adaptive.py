"""Adaptive D-NS search: choose each next laser position where it shrinks the interval fastest.

Start from a few positions spread over the span; after each tune, re-fit the branches and the
D-NS (:func:`nullspot.experiment.dns.d_ns`, as ``analyze-sweep`` does on the same tunes). The
next position goes near the current estimate, alternately on either side (the zero crossing is
pinned best by points that straddle it): no nearer than half the current half-width, and laid
out outward about |B/A|/2.3 apart (:func:`_quadrature_length_um`) so that the positions round the
null fix the projection axis as well as the zero. Every position is one the instrument can reach
(:func:`~nullspot.instrument.protocol.reachable_position`: the stage grid
``lo + k·stage_resolution_um``, or a replay's recorded positions) and none is measured twice, so
the search never asks for a step finer than the stage resolves.

Stop when the interval is narrower than ``tol_um`` *and* comes from d_ns's local fit (the
positions nearest the null, where a low-order polynomial describes the signed response), when the
position budget is spent, when every reachable position has been measured or when further
positions stop narrowing the interval (:func:`_stalled`); only the first counts as converged. An
interval from one polynomial across the sparse start positions does not count: the lever's
response is not a cubic over a 30 µm span, and with 2–4 residual degrees of freedom that model
error stays invisible (with slope detection such runs stopped after 6 tunes with a 0.7 nm
interval 0.3 nm off the null).

:func:`adaptive_d_ns` runs the search in memory; :func:`acquire_adaptive` writes it as a run folder
exactly like a dense :func:`~nullspot.instrument.workflow.acquire` (tunes only: the log lists the
positions measured, in the order measured, with an empty ``image_path``) and resumes like one: the
search is replayed on the tunes already in the folder and continues where it stopped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..experiment.branches import fit_branches
from ..experiment.dns import d_ns
from ..experiment.errors import AnalysisError
from ..experiment.spectrogram import spectrogram
from ..store import StoreError
from .protocol import Instrument, reachable_position
from .workflow import LoadFolder, checked_run, run_folder

__all__ = ["acquire_adaptive", "adaptive_d_ns"]


def _check(span_um, tol_um: float, start_points: int, max_points: int) -> tuple[float, float]:
    lo, hi = (float(v) for v in span_um)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ParameterError(f"span must satisfy START < END, got {tuple(span_um)}")
    if not (tol_um > 0) or start_points < 3 or max_points < start_points:
        raise ParameterError("need tol_um > 0, start_points ≥ 3 and max_points ≥ start_points")
    return lo, hi


def _fitted_locally(res, positions: Sequence[float]) -> bool:
    """The D-NS came from d_ns's local fit: a signed-response fit over a window narrower than
    the measured span (the positions nearest the null), not one polynomial across all of them."""
    if res.method != "signed resonant response" or res.position_um is None:
        return False
    return bool(2 * res.signed_fit.x_scale < (max(positions) - min(positions)) * (1 - 1e-9))


def _quadrature_length_um(branches, res) -> float | None:
    """|B/A| (µm): the quadrature residue B of the resonant peak at the null over the slope A of
    its in-phase part (R ≈ A·(x − x_n) + iB near the null). The projection axis, and with it the
    zero, is pinned only by positions spread over more than this length (the axis's share of the
    D-NS error, :func:`nullspot.experiment.dns.d_ns`, is (|B/A|/rms spread) times the zero's own),
    so the search lays its positions round the null about |B/A|/2.3 apart: eight of them then
    spread |B/A| rms. None when there is no zero to measure it at."""
    if res.position_um is None or not res.signed.slope:
        return None
    pos = branches["position"].values.astype(float)
    R = branches["peak_re"].values + 1j * branches["peak_im"].values
    q = (R * np.exp(-1j * np.radians(res.phase_axis_deg))).imag
    near = np.argsort(np.abs(pos - res.position_um), kind="stable")[:3]
    b = float(abs(np.mean(q[near])) / abs(res.signed.slope))
    return b if math.isfinite(b) and b > 0 else None


STALL_STEPS = 4  # local-fit steps without a 5 % narrower interval after which the search stops


def _stalled(history: list[dict]) -> bool:
    """The last :data:`STALL_STEPS` positions did not narrow the local fit's interval by 5 %: it is
    noise-limited at d_ns's local window (the positions nearest the null: at most 8 while fewer
    than 27 are measured, fewer where a quadratic does not describe 8), and positions farther out
    do not enter that window — stop, not converged."""
    local = [h["width_um"] for h in history if h["local_fit"] and h["width_um"] is not None]
    return len(local) > STALL_STEPS and min(local[-STALL_STEPS:]) > 0.95 * local[-STALL_STEPS - 1]


def _search(inst: Instrument, span: tuple[float, float], measure: Callable, *, tol_um: float,
            start_points: int, max_points: int) -> dict:
    """The search; ``measure(p)`` returns the tune (an xarray Dataset as read_tune gives) at ``p``."""
    lo, hi = span
    tunes: list = []
    pos: list[float] = []

    def take(p: float | None) -> bool:
        if p is None:
            return False
        tunes.append(measure(p))
        pos.append(float(p))
        return True

    for p in np.linspace(lo, hi, start_points):
        take(reachable_position(inst, float(p), pos, span))
    history = []
    side, cluster = 1, 0
    coarse = (hi - lo) / max(start_points - 1, 1) / 4
    step = coarse  # until the quadrature residue is measured
    while True:
        try:
            branches = fit_branches(spectrogram(tunes, pos))
            res = d_ns(branches)
            est, ci, local = res.position_um, res.ci_um, _fitted_locally(res, pos)
        except AnalysisError:
            est, ci, local = None, None, False
        width = None if ci is None else float(ci[1] - ci[0])
        history.append({"n_positions": len(pos), "d_ns_um": est, "ci_um": None if ci is None else list(ci),
                        "width_um": width, "local_fit": local})
        if width is not None and local and width < tol_um:
            break
        if len(pos) >= max_points or _stalled(history):
            break
        if est is None or not (lo <= est <= hi):
            srt = np.sort(pos)
            i = int(np.argmax(np.diff(srt)))
            nxt = float(srt[i] + (srt[i + 1] - srt[i]) / 2)
        else:
            b = _quadrature_length_um(branches, res)
            if b is not None:
                step = min(b / 2.3, coarse)
            half = 0.5 * (width if width is not None else (hi - lo) / 4)
            nxt = float(np.clip(est + side * max(0.5 * half, step * (cluster // 2 + 0.5)), lo, hi))
            side, cluster = -side, cluster + 1
        if not take(reachable_position(inst, nxt, pos, span, side=-side)):
            break  # every position the instrument offers in the span has been measured
    last = history[-1]
    return {"positions_um": pos, "history": history, "d_ns_um": last["d_ns_um"], "d_ns_ci_um": last["ci_um"],
            "converged": last["width_um"] is not None and last["local_fit"] and last["width_um"] < tol_um,
            "n_positions": len(pos)}


def adaptive_d_ns(inst: Instrument, load_nn: float, span_um: tuple[float, float], *, tol_um: float = 0.2,
                  start_points: int = 5, max_points: int = 30, tune_points: int = 1000,
                  tune_half_width_hz: float = 60e3, locate_window_hz: tuple[float, float] = (150e3, 800e3)) -> dict:
    """The adaptive search at one load, in memory (no files); returns the history and the D-NS.

    The tune window and points follow :func:`~nullspot.instrument.workflow.acquire`: the
    instrument's own fixed window when it has one, else ±``tune_half_width_hz`` round the
    resonance located at the span's start."""
    import xarray as xr

    from .workflow import tune_window

    lo, hi = _check(span_um, tol_um, start_points, max_points)
    inst.set_load(load_nn)
    fixed, points, _, _ = tune_window(inst, lo, locate_window_hz=locate_window_hz,
                                      tune_half_width_hz=tune_half_width_hz, tune_points=tune_points)

    def measure(p: float):
        inst.move_laser(p)
        t = inst.acquire_tune(*fixed, points, None)
        return xr.Dataset({"amplitude": ("frequency", t.amplitude_v), "phase": ("frequency", t.phase_deg)},
                          coords={"frequency": t.frequency_hz})

    r = _search(inst, (lo, hi), measure, tol_um=tol_um, start_points=start_points, max_points=max_points)
    return {"load_nN": float(load_nn), **r}


def acquire_adaptive(inst: Instrument, loads_nn: Sequence[float], span_um: Sequence[float], out: str | Path, *,
                     tol_um: float, resume: bool = False, start_points: int = 5, max_points: int = 30,
                     tune_points: int = 1000, tune_half_width_hz: float = 60e3,
                     locate_window_hz: tuple[float, float] = (150e3, 800e3)) -> dict:
    """The adaptive search at every load, written as a run folder like a dense ``acquire``
    (``run.json``, ``L<load>nN/`` with ``Tune_LaserSweep_*`` files, the sweep log and
    ``window.json``, and ``truth.json`` for a virtual instrument; no images).

    ``span_um``: the positions whose range the search may use. ``resume``: continue an interrupted
    run in ``out`` started with the same arguments — the search is replayed on the tunes its log
    lists (no instrument call) and measures from where it stopped, so the finished folder equals
    the uninterrupted run's. Returns the run summary with ``adaptive``: one search result per load.
    """
    from ..experiment.io import read_tune

    positions = [float(v) for v in span_um]
    lo, hi = _check((min(positions), max(positions)), tol_um, start_points, max_points)
    loads, _ = checked_run(inst, loads_nn, [lo, hi])
    settings = {"tune_half_width_hz": tune_half_width_hz, "tune_points": tune_points, "scan_size_m": None,
                "image_lines": None, "image_points": None,
                "adaptive": {"tol_um": tol_um, "start_points": start_points, "max_points": max_points}}
    results = []
    with run_folder(inst, out, loads, positions, settings, resume=resume) as run:
        for load in loads:
            sweep = run.load_folder(load, lo, locate_window_hz=locate_window_hz,
                                    tune_half_width_hz=tune_half_width_hz, tune_points=tune_points)
            on_file = sweep.measured
            measure = _replaying(sweep, read_tune)
            r = _search(inst, (lo, hi), measure, tol_um=tol_um, start_points=start_points, max_points=max_points)
            if measure.replayed < on_file:
                raise StoreError(f"{sweep.folder} lists {on_file} positions, but the search with these "
                                 f"arguments stops after {measure.replayed}: not the same run")
            run.finish_load(sweep, (lo, hi), r["n_positions"])
            results.append({"load_nN": load, **r})
        return run.summary(adaptive=results)


def _replaying(sweep: LoadFolder, read_tune) -> Callable:
    """``measure(p)`` for the search on a run folder: the tune already on file for the next log
    row (a resumed run; it must be at ``p``), else a new one acquired and written; the search
    always reads the tune back from its file, so a resumed search takes the same steps."""

    def measure(p: float):
        i = measure.calls
        measure.calls += 1
        if i < sweep.measured:
            if abs(sweep.position(i) - p) > 1e-6:
                raise StoreError(f"{sweep.folder}: position {i} of the log is {sweep.position(i):g} µm, the search "
                                 f"asks for {p:g} µm: the folder was written by another search; resume needs the "
                                 "same arguments")
            measure.replayed += 1
            return read_tune(sweep.tune_path(i))
        return read_tune(sweep.measure(p))

    measure.calls = 0
    measure.replayed = 0
    return measure
