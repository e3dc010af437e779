"""Replay a recorded sweep as an instrument: ``nullspot acquire --instrument replay:DIR``.

``DIR`` is a sweep folder as an Asylum instrument writes it (Igor-text tunes + the sweep log, e.g.
the shared 1000 nN sample) or a run folder of ``acquire`` (one such folder per load). The replay
instrument serves what was recorded and nothing else:

* ``set_load`` picks the sweep recorded at that load (within 0.1 % or 1 nN);
* ``move_laser`` goes to a recorded position (within ``tolerance_um``), otherwise it refuses with
  the list of recorded positions;
* ``acquire_tune`` returns that position's recorded tune (its own frequency window, whatever window
  was asked for; refused only if the two do not overlap), with the recorded file as ``source_file``
  so a replayed run folder holds the original files;
* ``acquire_image`` returns the recorded frame (``PFM_<same stem>.ibw`` or the log's image file),
  or refuses when none was recorded;
* ``stage_resolution_um`` is the recorded spacing (the largest step of which every recorded
  position is a multiple) and ``positions_um`` lists the recorded positions, so an adaptive search
  keeps to positions that exist.

This measures how few tunes the adaptive D-NS search needs on real data.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from .protocol import ImageData, InstrumentError, TuneData
from .registry import InstrumentEntrypoint


@dataclass(frozen=True)
class RecordedSweep:
    """One recorded load: tune files by position (sorted) with their data as read once, the images
    found, the log's bias."""

    load_nn: float
    folder: Path
    positions_um: np.ndarray
    tune_files: tuple[Path, ...]
    tunes: tuple  # the tune Datasets of ``tune_files`` (``read_tune``), read once when the folder is opened
    image_files: tuple[Path | None, ...]
    dc_bias_v: float
    skipped: tuple[dict, ...] = ()


def recorded_spacing(positions_um: np.ndarray, tolerance_um: float) -> float:
    """The largest step s with every position = first + k·s (within ``tolerance_um``)."""
    p = np.sort(np.asarray(positions_um, float))
    d = np.diff(p)
    if d.size == 0:
        return math.inf
    dmin = float(d.min())
    offsets = p - p[0]
    for k in range(1, 1001):
        s = dmin / k
        if s < 2 * tolerance_um:
            break
        if np.all(np.abs(offsets / s - np.round(offsets / s)) * s <= tolerance_um):
            return s
    return dmin


def _image_for(tune: Path, index: int | None, log) -> Path | None:
    stem = tune.stem[5:] if tune.stem.lower().startswith("tune_") else tune.stem
    for cand in (tune.with_name(f"PFM_{stem}.ibw"),):
        if cand.exists():
            return cand
    if log is not None and index is not None and "image_path" in log.columns and index < len(log):
        name = re.split(r"[\\/]", str(log["image_path"].iloc[index]))[-1]
        cand = tune.parent / name
        if name and cand.exists():
            return cand
    return None


def read_recorded(folder: str | Path) -> list[RecordedSweep]:
    """The recorded sweeps in ``folder``: itself, or each sub-folder that holds tunes."""
    from ..experiment.errors import DataWarning
    from ..experiment.io import index_from_name, load_tunes

    root = Path(folder)
    if not root.is_dir():
        raise ParameterError(f"replay needs a recorded sweep folder, {root} is not a folder")
    subs = sorted(p for p in root.iterdir() if p.is_dir() and any(p.glob("Tune*.txt")))
    folders = subs or [root]
    sweeps = []
    for f in folders:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DataWarning)  # skipped files are kept in ``skipped``
            try:
                sf = load_tunes([f])
            except Exception as exc:
                raise ParameterError(f"cannot replay {f}: {exc}") from None
        log = sf.log  # the folder's sweep log, as load_tunes read it (None: no log)
        loads = sf.loads_nn[np.isfinite(sf.loads_nn)]
        if not loads.size:
            raise ParameterError(f"cannot replay {f}: no load in its log (load_nN) or file names (_L<load>nN)")
        bias = 0.0
        if log is not None and "dc_bias_V" in log.columns and np.isfinite(log["dc_bias_V"]).any():
            bias = float(np.nanmedian(log["dc_bias_V"].to_numpy(float)))
        images = tuple(_image_for(p, index_from_name(p.name), log) for p in sf.paths)
        sweeps.append(RecordedSweep(float(np.median(loads)), f, np.asarray(sf.positions_um, float),
                                    tuple(sf.paths), tuple(sf.tunes), images, bias, tuple(sf.skipped)))
    sweeps.sort(key=lambda s: s.load_nn)
    return sweeps


def _fmt_list(values, unit: str) -> str:
    return ", ".join(f"{v:g}" for v in values) + f" {unit}"


class ReplayInstrument:
    """An :class:`~nullspot.instrument.protocol.Instrument` that serves a recorded sweep folder."""

    def __init__(self, folder: str | Path, *, tolerance_um: float = 0.01) -> None:
        if not (math.isfinite(tolerance_um) and tolerance_um > 0):
            raise ParameterError(f"tolerance_um must be a positive distance in µm, got {tolerance_um!r}")
        self.folder = Path(folder)
        self.tolerance_um = float(tolerance_um)
        self.sweeps = read_recorded(folder)
        self._sweep: RecordedSweep | None = None
        self._position_um: float | None = None
        common = set.intersection(*(set(np.round(s.positions_um, 6)) for s in self.sweeps))
        self._common = np.array(sorted(common), float)

    # -- what was recorded ------------------------------------------------------------------------
    @property
    def loads_nn(self) -> list[float]:
        """Loads (nN) recorded in the folder."""
        return [s.load_nn for s in self.sweeps]

    @property
    def positions_um(self) -> np.ndarray:
        """Recorded positions at the current load (before ``set_load``: those recorded at every load)."""
        return self._sweep.positions_um if self._sweep is not None else self._common

    @property
    def stage_resolution_um(self) -> float:
        """The recorded position spacing (µm)."""
        return recorded_spacing(self.positions_um, self.tolerance_um)

    @property
    def dc_bias_v(self) -> float:
        """The DC bias (V) of the current (or first) recorded sweep."""
        return (self._sweep or self.sweeps[0]).dc_bias_v

    # -- protocol ---------------------------------------------------------------------------------
    def set_load(self, load_nn: float) -> None:
        """Select the sweep recorded at ``load_nn`` (within 1 nN or 0.1 %); refused otherwise."""
        for s in self.sweeps:
            if abs(s.load_nn - load_nn) <= max(1.0, 1e-3 * s.load_nn):
                self._sweep = s
                return
        raise ParameterError(f"no sweep recorded at {load_nn:g} nN in {self.folder}; recorded: "
                             f"{_fmt_list(self.loads_nn, 'nN')}")

    def _find(self, position_um: float, positions: np.ndarray) -> int:
        if positions.size and isinstance(position_um, (int, float)) and math.isfinite(position_um):
            i = int(np.argmin(np.abs(positions - position_um)))
            if abs(positions[i] - position_um) <= self.tolerance_um:
                return i
        shown = f"{float(position_um):g}" if isinstance(position_um, (int, float)) else repr(position_um)
        raise ParameterError(f"laser position {shown} µm was not recorded in {self.folder} (within "
                             f"{self.tolerance_um:g} µm); recorded: {_fmt_list(positions, 'µm')}")

    def check_position(self, position_um: float) -> None:
        """Refuse (without moving) a position that was not recorded."""
        self._find(position_um, self.positions_um)

    def move_laser(self, position_um: float) -> None:
        """Go to a recorded position; refused for any other."""
        self._find(position_um, self.positions_um)
        self._position_um = float(position_um)

    def _current(self) -> tuple[RecordedSweep, int]:
        if self._sweep is None or self._position_um is None:
            raise InstrumentError("set_load and move_laser before acquiring from the replay")
        return self._sweep, self._find(self._position_um, self._sweep.positions_um)

    def acquire_tune(self, f_start_hz: float, f_stop_hz: float, points: int, drive_v: float | None = None) -> TuneData:
        """The recorded tune at the current load and position, its file unchanged (as read when the
        folder was opened; the arrays are copies, so a caller may change them)."""
        s, i = self._current()
        path = s.tune_files[i]
        ds = s.tunes[i]
        f = ds["frequency"].values.copy()
        if f[-1] < f_start_hz or f[0] > f_stop_hz:
            raise InstrumentError(f"the tune recorded at {s.positions_um[i]:g} µm ({path.name}) spans "
                                  f"{f[0] / 1e3:.1f}–{f[-1] / 1e3:.1f} kHz, outside the requested "
                                  f"{f_start_hz / 1e3:.1f}–{f_stop_hz / 1e3:.1f} kHz")
        phase = ds["phase"].values.copy() if "phase" in ds else np.zeros_like(f)
        meta: dict[str, Any] = {**ds.attrs.get("note", {}), "LaserPositionUm": float(s.positions_um[i]),
                                "Instrument": f"replay of {s.folder}"}
        return TuneData(f, ds["amplitude"].values.copy(), phase, meta, source_file=path)

    def acquire_image(self, scan_size_m: float, lines: int, points: int) -> ImageData:
        """The recorded image at the current load and position; refused if none was recorded."""
        from ..experiment.io import read_ibw

        s, i = self._current()
        path = s.image_files[i]
        if path is None:
            raise InstrumentError(f"no PFM image was recorded at {s.positions_um[i]:g} µm in {s.folder} "
                                  f"(looked for PFM_{s.tune_files[i].stem[5:]}.ibw and the log's image_path); "
                                  "replay tunes only with --adaptive-tol-um")
        ds = read_ibw(path)
        layers = {n: np.asarray(ds[n].values) for n in ds.data_vars}
        return ImageData(layers, float(ds.attrs["scan_size_m"]),
                         {**ds.attrs.get("note", {}), "Instrument": f"replay of {s.folder}"}, source_file=path)


class ReplayEntrypoint(InstrumentEntrypoint):
    """``--instrument replay:DIR``."""

    description = "replays a recorded sweep folder (Asylum tunes + log, or an acquire run folder)"
    usage = "replay:DIR"

    def open(self, target: str | None = None, **options: Any) -> ReplayInstrument:
        """A :class:`ReplayInstrument` on the recorded folder ``target`` (required)."""
        if not target:
            raise ParameterError("--instrument replay needs the recorded folder: --instrument replay:DIR")
        return ReplayInstrument(target, **options)
