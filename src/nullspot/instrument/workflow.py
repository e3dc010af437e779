"""The automated workflow of Fig. 3a: for each load and laser position, a tune and a PFM image.

The run folder holds one sub-folder per load (``L<load>nN``) with exactly the files an Asylum run
produces and :mod:`nullspot.experiment` reads: Igor-text tunes ``Tune_LaserSweep_X<nm>_..._<i>.txt``,
PFM images ``PFM_LaserSweep_X<nm>_..._<i>.ibw`` and the sweep log CSV whose row i belongs to file i.
Every file is written atomically and the log only lists finished positions, so an interrupted run
is consistent and ``resume`` continues it. A virtual instrument also gets ``truth.json``. When the
instrument saved its own file for a tune or an image (``TuneData.source_file``, e.g. Igor's
``Save/T`` of an Asylum tune) that file is copied in byte for byte; otherwise it is written from the
arrays. Positions are validated before anything moves (``check_position`` where the instrument has
one, so a real stage is not driven through the whole run just to check it). The adaptive search
(:func:`nullspot.instrument.adaptive.acquire_adaptive`) writes the same folder through the same
:func:`run_folder` and :class:`LoadFolder`, with the positions it chose.
"""

from __future__ import annotations

import contextlib
import json
import math
import shutil
from collections.abc import Sequence
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import LOCK_NAME, clean_leftovers, folder_lock, write_with
from ..errors import NullspotError, ParameterError
from ..experiment.io import read_log, write_ibw, write_log, write_tune
from ..store import StoreError
from .protocol import Instrument, InstrumentError


def _atomic(path: Path, writer) -> Path:
    """``writer(tmp)`` then rename: :func:`nullspot.atomic.write_with` (exclusive, unpredictable
    temporary name, never through a symlink)."""
    return write_with(path, writer, option="--out")


def _tag(v: float) -> str:
    return f"{v:+.3f}".replace("+", "p").replace("-", "m").replace(".", "p")


def locate_resonance(inst: Instrument, f_lo: float, f_hi: float, points: int = 400) -> float:
    """A wide locating tune; the peak must stand out (≥ 3× the median) and not sit on the edge."""
    t = inst.acquire_tune(f_lo, f_hi, points, None)
    a = np.asarray(t.amplitude_v)
    i = int(np.argmax(a))
    if i in (0, a.size - 1) or a[i] < 3 * np.median(a):
        raise InstrumentError(f"the tune window {f_lo / 1e3:g}–{f_hi / 1e3:g} kHz misses the contact resonance "
                              f"(largest response at its edge, {t.frequency_hz[i] / 1e3:.1f} kHz)")
    return float(t.frequency_hz[i])


def tune_window(inst: Instrument, first_position: float, *, locate_window_hz: tuple[float, float],
                tune_half_width_hz: float, tune_points: int, f_center: float | None = None):
    """(window (Hz), points, centre (Hz), located) of one load's tunes: the instrument's own fixed
    window and points when it has them (an operator-set window, e.g. the realistic virtual preset),
    else ±``tune_half_width_hz`` round the contact resonance — ``f_center`` when it is known (a
    resumed run's window.json), else located with a wide tune at ``first_position`` (``located``)."""
    points = getattr(inst, "tune_points", None) or tune_points
    fixed = getattr(inst, "tune_window_hz", None)
    if fixed is not None:
        return fixed, points, 0.5 * (fixed[0] + fixed[1]), False
    located = f_center is None
    if located:
        inst.move_laser(first_position)
        f_center = locate_resonance(inst, *locate_window_hz)
    return (max(f_center - tune_half_width_hz, 1.0), f_center + tune_half_width_hz), points, f_center, located


def model_positions_um(inst: object, loads_nn: Sequence[float], *, step_um: float = 1.0, count: int = 30,
                       margin_um: float = 5.0) -> list[float] | None:
    """Default laser positions of a run on an instrument with a model (a ``truth`` method and a
    ``position_of`` stage map, i.e. the virtual instrument): ``count`` positions ``step_um`` apart that
    cover, with ``margin_um`` to spare, every operating point the model predicts for the loads — the
    null spot and the blind spots of trace, retrace and average — and end no closer than 1 µm to the
    free end (a spot centred beyond it is not a position on the lever). None for other instruments."""
    truth, position_of = getattr(inst, "truth", None), getattr(inst, "position_of", None)
    probe = getattr(getattr(inst, "config", None), "probe", None)
    if truth is None or position_of is None or probe is None:
        return None
    clamp, free_end = position_of(0.0), position_of(probe.length)
    points = []
    for load in loads_nn:
        near_end = (free_end - 10.0, free_end - 10.0)  # the model's points do not depend on the span
        t = truth(float(load), near_end)
        model = [v for v in (t.get("model_point_ns_um"), t.get("model_point_esbs_um")) if v is not None]
        if model:  # the spot-averaged points, searched around the model's (truth widens by 10 µm)
            t = truth(float(load), (max(min(model), clamp + 10.0), min(max(model), free_end - 10.0)))
        points += [t.get("ns_um"), *t.get("esbs_um", {}).values(), *model]
    points = [p for p in points if p is not None and math.isfinite(p)]
    if not points:
        return None
    hi = step_um * math.floor(min(max(points) + margin_um, free_end - 1.0) / step_um + 1e-9)
    lo = max(min(hi - (count - 1) * step_um, step_um * math.floor((min(points) - margin_um) / step_um)),
             step_um * math.ceil(clamp / step_um))
    return [float(v) for v in np.arange(lo, hi + step_um / 2, step_um)]


def acquire(
    inst: Instrument,
    loads_nn: Sequence[float],
    positions_um: Sequence[float],
    out: str | Path,
    *,
    resume: bool = False,
    locate_window_hz: tuple[float, float] = (150e3, 800e3),
    tune_half_width_hz: float = 60e3,
    tune_points: int = 1000,
    scan_size_m: float = 10e-6,
    image_lines: int = 16,
    image_points: int = 128,
    progress: bool = False,
) -> dict[str, Any]:
    """Run loads × positions on ``inst`` into the run folder ``out``; returns a summary."""
    loads, pos = checked_run(inst, loads_nn, positions_um)
    image = (scan_size_m, image_lines, image_points)
    settings = {"tune_half_width_hz": tune_half_width_hz, "tune_points": tune_points, "scan_size_m": scan_size_m,
                "image_lines": image_lines, "image_points": image_points, "adaptive": None}
    with run_folder(inst, out, loads, pos, settings, resume=resume) as run:
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(loads) * len(pos), desc="acquire", unit="pos", leave=False)
        try:
            for load in loads:
                sweep = run.load_folder(load, pos[0], locate_window_hz=locate_window_hz,
                                        tune_half_width_hz=tune_half_width_hz, tune_points=tune_points)
                for i, p in enumerate(pos):
                    if i >= sweep.measured:
                        sweep.measure(p, image)
                    if bar is not None:
                        bar.update(1)
                run.finish_load(sweep, (min(pos), max(pos)), len(pos))
        finally:
            if bar is not None:
                bar.close()
        return run.summary(positions=len(pos))


def checked_run(inst: Instrument, loads_nn: Sequence[float], positions_um: Sequence[float]):
    """The run's loads and positions as floats, validated before anything moves (``check_position``
    where the instrument has one, so a real stage is not driven through the run just to check it)."""
    loads = [float(v) for v in loads_nn]
    pos = [float(v) for v in positions_um]
    if not loads or any(not (math.isfinite(v) and v > 0) for v in loads):
        raise ParameterError("loads must be a non-empty list of positive forces in nN")
    if not pos or any(not math.isfinite(v) for v in pos):
        raise ParameterError("positions must be a non-empty list of finite stage positions in µm")
    check = getattr(inst, "check_position", inst.move_laser)
    for p in pos:  # fail early, before anything is written, on positions off the lever or the stage
        check(p)
    return loads, pos


@contextlib.contextmanager
def run_folder(inst: Instrument, out: str | Path, loads: list[float], positions: list[float], settings: dict,
               *, resume: bool):
    """The run folder ``out``, locked against a second writer, with its ``run.json`` (loads,
    positions, settings): a new folder must be empty, a resumed one must have been started with
    the same loads, positions and settings. Yields the :class:`_Run` that writes into it."""
    run = Path(out)
    if run.exists() and not run.is_dir():
        raise StoreError(f"--out {run}: is a file, not a run folder")
    with folder_lock(run):  # a second writer of the same folder gets an error naming this pid
        if not resume and any(p.name != LOCK_NAME for p in run.iterdir()):
            raise StoreError(f"{run} already holds a run; use --resume to continue it or choose another folder")
        clean_leftovers(run)  # temporaries a killed run left behind
        meta_path = run / "run.json"
        meta = {"loads_nN": loads, "positions_um": positions, **settings}
        if meta_path.exists():
            try:
                old = json.loads(meta_path.read_text())
            except (OSError, ValueError):
                raise StoreError(f"{meta_path} is unreadable; cannot resume that run") from None
            if not isinstance(old, dict) or {k: old.get(k) for k in meta} != meta:
                raise StoreError(f"{run} was started with other loads/positions/settings; resume needs the same ones")
        else:
            _atomic(meta_path, lambda p: p.write_text(json.dumps(meta, indent=1)))
        yield _Run(inst, run, loads)


class _Run:
    """Writes one run folder: a :class:`LoadFolder` per load, ``truth.json`` for a virtual instrument."""

    def __init__(self, inst: Instrument, root: Path, loads: list[float]) -> None:
        self.inst, self.root, self.loads = inst, root, loads
        self.bias_v = float(getattr(inst, "dc_bias_v", 0.0))
        self.acquired = 0  # positions of the run so far (resumed ones included): the log's clock
        self.truths: dict[str, dict] = {}

    def load_folder(self, load: float, first_position: float, **window) -> "LoadFolder":
        return LoadFolder(self.inst, self.root, load, first_position, self.bias_v, self.acquired, **window)

    def finish_load(self, sweep: "LoadFolder", span_um: tuple[float, float], positions: int) -> None:
        """After a load: count its ``positions`` and write the model's truth over ``span_um``."""
        self.acquired += positions
        if hasattr(self.inst, "truth"):
            self.truths[f"{sweep.load:g}"] = self.inst.truth(sweep.load, span_um)
            _write_truth(self.root, self.truths, self.inst)

    def summary(self, **extra) -> dict[str, Any]:
        return {"run": str(self.root), "loads_nN": self.loads, **extra, "acquired": self.acquired,
                "truth": str(self.root / "truth.json") if self.truths else None}


class LoadFolder:
    """One load's folder ``L<load>nN`` of a run: the tune window, the sweep log (row i = the i-th
    finished position) and :meth:`measure`, which acquires at a position and writes its files and
    log row atomically. ``measured`` positions (from an interrupted run's log) are kept, and
    :meth:`tune_path` names the tune file of each."""

    def __init__(self, inst: Instrument, run: Path, load: float, first_position: float, bias_v: float,
                 clock_start: int, *, locate_window_hz: tuple[float, float], tune_half_width_hz: float,
                 tune_points: int) -> None:
        self.inst, self.load, self.bias_v, self.clock_start = inst, float(load), bias_v, clock_start
        self.folder = run / f"L{int(round(load))}nN"
        if self.folder.is_symlink():
            raise StoreError(f"{self.folder} is a symbolic link; a run folder's load folders must be real folders")
        self.folder.mkdir(exist_ok=True)
        self.log_path = self.folder / f"LaserSweep_log_DC{_tag(bias_v)}V_L{int(round(load))}nN.csv"
        self.rows = _rows(self.log_path)
        inst.set_load(self.load)
        state = self.folder / "window.json"
        known = None
        if getattr(inst, "tune_window_hz", None) is None and state.exists():
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                known = float(json.loads(state.read_text())["f_center_hz"])
        self.window_hz, self.tune_points, self.f_center, located = tune_window(
            inst, first_position, locate_window_hz=locate_window_hz, tune_half_width_hz=tune_half_width_hz,
            tune_points=tune_points, f_center=known)
        if located:
            _atomic(state, lambda p: p.write_text(json.dumps({"f_center_hz": self.f_center})))

    @property
    def measured(self) -> int:
        """Positions finished (listed in the log)."""
        return len(self.rows)

    def position(self, i: int) -> float:
        """Stage position (µm) of the i-th finished position."""
        return float(self.rows[i]["position_x_um"])

    def _stem(self, i: int, p: float) -> str:
        return f"LaserSweep_X{int(round(p * 1000)):03d}_DC{_tag(self.bias_v)}V_L{int(round(self.load))}nN_{i:04d}"

    def tune_path(self, i: int) -> Path:
        """The tune file of the i-th finished position."""
        return self.folder / f"Tune_{self._stem(i, self.position(i))}.txt"

    def measure(self, p: float, image: tuple[float, int, int] | None = None) -> Path:
        """Tune (and, with ``image`` = (scan size m, lines, points), a PFM image) at stage position
        ``p``; the files, then the log row, written atomically. Returns the tune file."""
        inst, i = self.inst, len(self.rows)
        inst.move_laser(p)
        tune = inst.acquire_tune(*self.window_hz, self.tune_points, None)
        frame = inst.acquire_image(*image) if image is not None else None
        stem = self._stem(i, p)
        tpath = self.folder / f"Tune_{stem}.txt"
        _atomic(tpath, tune_file_writer(tune, {"LaserPositionUm": p}))
        ipath = None
        if frame is not None:
            ipath = self.folder / f"PFM_{stem}.ibw"
            _atomic(ipath, _copy_from(frame.source_file) if frame.source_file is not None else
                    lambda q: write_ibw(q, frame.layers, scan_size_m=frame.scan_size_m,
                                        note=frame.metadata, name=f"PFM{i:04d}"))
        self.rows.append({"position_x_um": p, "dc_bias_V": self.bias_v, "load_nN": self.load,
                          "setpoint_V": tune.metadata.get("DeflectionSetpointVolts", self.load * 1e-3),
                          "invols_m_per_V": tune.metadata.get("InvOLS", float("nan")),
                          "resonance_freq_Hz": self.f_center, "q_factor": float("nan"),
                          "image_path": "" if ipath is None else ipath.name,
                          "timestamp": (_T0 + timedelta(seconds=90 * (self.clock_start + i))).strftime(
                              "%Y-%m-%d %H:%M:%S")})
        rows = list(self.rows)
        _atomic(self.log_path, lambda q: write_log(q, rows))
        return tpath


_T0 = datetime(2026, 1, 1, 12, 0, 0)  # the virtual log's clock: 90 s per position from here


def _copy_from(source: Path):
    """A writer for :func:`_atomic` that copies the instrument's own file."""
    return lambda q: shutil.copyfile(source, q)


def tune_file_writer(tune, note: dict | None = None):
    """The writer of one tune's file: a copy of the instrument's own file when it saved one
    (``tune.source_file``, e.g. the Asylum Igor-text tune or a replayed recording), otherwise
    the Igor-text file of its arrays with the instrument's metadata (plus ``note``)."""
    if tune.source_file is not None:
        return _copy_from(tune.source_file)
    return lambda q: write_tune(q, tune.frequency_hz, tune.amplitude_v, tune.phase_deg,
                                note={**tune.metadata, **(note or {})})


def _rows(log_path: Path) -> list[dict]:
    if not log_path.exists():
        return []
    try:
        df = read_log(log_path)
    except NullspotError:
        return []
    return [dict(r) for _, r in df.iterrows()]


def _write_truth(run: Path, truths: dict, inst) -> None:
    cfg = getattr(inst, "config", None)
    doc = {"loads_nN": [t["load_nN"] for t in truths.values()], "per_load": list(truths.values()),
           "coordinate": "laser stage position in µm (positions run toward the free end)",
           "detection": getattr(cfg, "detection", None),
           "stage_origin_from_end_um": getattr(cfg, "origin_from_end_um", None)}
    _atomic(run / "truth.json", lambda p: p.write_text(json.dumps(doc, indent=1)))
