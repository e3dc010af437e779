"""Asylum Research microscopes (MFP-3D, Cypher, Vero) through Igor Pro's COM automation server.

:class:`AsylumInstrument` implements :class:`~nullspot.instrument.protocol.Instrument` on the object
model public automation code uses: ``app.Execute(cmd)`` runs one line of Igor command language,
``app.DataFolder(path).Wave(name)`` reads waves (``GetDimensions``, ``GetNumericWavePointValue``,
``GetNumericWaveData``, ``DimensionLabel``). Every command string and data location is a field of
:class:`IgorCommands` — the one place a lab corrects them for its software version (also from a
settings file: ``--instrument asylum:SETTINGS.toml`` with a ``[commands]`` table).

Safety behaviour:

* Loads above ``max_load_nn`` (3000 nN) are refused; the setpoint in volts is load / (k · InvOLS)
  with k and InvOLS read from the master variables (again after every laser move: an optical
  lever's InvOLS depends on the spot position), and it is read back after the settle time.
* The tip is withdrawn before every laser move and re-engaged at the load afterwards; the stage
  moves relatively (``DoLDMove``) and the absolute position is tracked here, from the position the
  laser is parked at when the driver opens; moves outside ``travel_um`` are refused.
* The DC bias is applied once when the driver opens and set back to 0 V on close and on any error
  (use it as a context manager). After an error the driver refuses further commands; open a new one.
* Every Igor call runs on one worker thread that owns the COM object and is waited for at most a
  timeout; a timeout or a failure is an :class:`InstrumentError` naming the command. A tune is
  polled until its waves are complete (the amplitude wave is cleared to NaN first, so a stale tune
  is never read), checked (sizes, finiteness, the requested window — no auto-centring) and saved by
  Igor as its own Igor-text file, which the workflow copies into the run folder.

pywin32 is imported only when the driver connects to a real Igor (extra ``asylum``, Windows only);
tests pass any object with the automation interface as ``igor``.
"""

from __future__ import annotations

import math
import queue
import shutil
import sys
import tempfile
import threading
import time
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field, fields, replace
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any, Callable

import numpy as np

from ..errors import ParameterError
from .protocol import DEFAULT_STAGE_RESOLUTION_UM, ImageData, InstrumentError, TuneData
from .registry import InstrumentEntrypoint

NEEDS = 'the Asylum driver needs Windows with Igor Pro and pywin32 (pip install "nullspot[asylum]" on the instrument PC)'
SERVER_GONE = -2147023174  # 0x800706BA RPC_S_SERVER_UNAVAILABLE: Igor went away; reconnect once


@dataclass(frozen=True)
class IgorCommands:
    """Every Igor command and data location the driver uses, as ``str.format`` templates.

    Defaults are the names seen in public Asylum automation code; check them against your
    instrument's software and override any field (``IgorCommands(bias='td_wv("ARC.Output.A", {volts})')``).
    Numbers are substituted with full precision.
    """

    # master variables (a 2-D wave whose rows are labelled by variable name)
    variables_folder: str = "root:packages:MFP3D:Main:Variables"
    variables_wave: str = "MasterVariablesWave"
    set_variable: str = 'PV("{name}", {value})'
    spring_constant: str = "SpringConstant"
    invols: str = "InvOLS"
    setpoint: str = "DeflectionSetpointVolts"
    base_suffix: str = "BaseSuffix"
    # feedback
    engage: str = 'SimpleEngageMe("")'
    withdraw: str = 'DoScanFunc("StopEngageButton")'
    # detection laser stage (relative move, µm)
    laser_move: str = "DoLDMove({dx_um}, {dy_um})"
    # tune
    tune_folder: str = "root:packages:MFP3D:Tune"
    tune_frequency: str = "Frequency"
    tune_phase: str = "Phase"
    tune_amplitude: str = "Amp"
    tune_center: str = "DriveFrequency"
    tune_width: str = "SweepWidth"
    tune_points: str = "SweepPoints"
    drive_amplitude: str = "DriveAmplitude"
    clear_wave: str = "{folder}:{wave} = NaN"
    tune_once: str = 'CanttuneFunc("DoTuneOnceButton")'
    set_data_folder: str = "SetDataFolder {folder}"
    root_folder: str = "root:"
    new_path: str = 'NewPath/O {name} "{path}"'
    tune_path_name: str = "TuneSavePath"
    save_tune: str = 'Save/T/O/P={path_name} {waves} as "{file}"'
    # image
    scan_size: str = "ScanSize"
    scan_lines: str = "ScanLines"
    scan_points: str = "ScanPoints"
    image_path_name: str = "SaveImage"
    base_name: str = 'root:Packages:MFP3D:Main:Variables:BaseName = "{name}"'
    check_suffix: str = "ARCheckSuffix()"
    start_frame: str = 'DoScanFunc("DoScan_0")'
    stop_scan: str = 'DoScanFunc("StopScan_0")'  # not in the public facts list: verify on your system
    image_file: str = "{base}{suffix:04d}.ibw"
    # DC bias output
    bias: str = 'td_wv("Cypher.Output.A", {volts})'
    # GetNumericWaveData type code (Igor NT_FP64)
    fp64: int = 4

    def pv(self, name: str, value: float) -> str:
        """The Igor command that sets master variable ``name`` to ``value``."""
        return self.set_variable.format(name=name, value=_num(value))


@dataclass(frozen=True)
class AsylumConfig:
    """Limits, timings and files of :class:`AsylumInstrument` (lab units in the names)."""

    progid: str = "IgorPro.Application"
    bias_v: float = 0.0  # DC bias applied once at open
    max_bias_v: float = 10.0
    max_load_nn: float = 3000.0
    max_setpoint_v: float = 10.0  # the deflection signal's range
    travel_um: tuple[float, float] = (-50.0, 50.0)  # stage coordinate; the laser is parked at start_position_um
    start_position_um: float = 0.0
    stage_resolution_um: float = DEFAULT_STAGE_RESOLUTION_UM
    settle_s: float = 5.0  # after engaging / changing the setpoint
    laser_settle_s: float = 1.0  # after a laser move
    command_timeout_s: float = 30.0  # any single Igor call
    safety_timeout_s: float = 60.0  # bias reset and withdraw after an error or on close
    tune_timeout_s: float = 120.0  # a tune to complete
    image_timeout_s: float = 1800.0  # a frame to be saved
    poll_s: float = 0.25
    setpoint_rtol: float = 1e-3  # read-back tolerance
    max_scan_m: float = 90e-6
    save_dir: str | None = None  # where Igor saves tunes and frames (default: a fresh temporary folder)
    image_base_name: str = "nullspotPFM"

    def __post_init__(self) -> None:
        for name in ("max_bias_v", "max_load_nn", "max_setpoint_v", "stage_resolution_um", "command_timeout_s",
                     "safety_timeout_s", "tune_timeout_s", "image_timeout_s", "poll_s", "setpoint_rtol", "max_scan_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a positive number, got {v!r}")
        for name in ("settle_s", "laser_settle_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} must be ≥ 0 s, got {v!r}")
        if not (math.isfinite(self.bias_v) and abs(self.bias_v) <= self.max_bias_v):
            raise ParameterError(f"bias_v must lie within ±{self.max_bias_v:g} V (max_bias_v), got {self.bias_v!r}")
        lo, hi = (float(v) for v in self.travel_um)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"travel_um must be (LOW, HIGH) µm with LOW < HIGH, got {self.travel_um!r}")
        if not lo <= self.start_position_um <= hi:
            raise ParameterError(f"start_position_um {self.start_position_um:g} lies outside travel_um {lo:g} … {hi:g}")


def _num(v: float) -> str:
    """A number as Igor reads it back exactly (integers without a decimal point)."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    v = float(v)
    if not math.isfinite(v):
        raise ParameterError(f"cannot send a non-finite number ({v}) to Igor")
    return repr(v)


def igor_path(path: str | Path) -> str:
    """A folder as an Igor path: ``C:\\Data\\run`` → ``C:Data:run:``, ``/tmp/run`` → ``tmp:run:``."""
    text = str(path)
    win = PureWindowsPath(text)
    if win.drive and len(win.drive) == 2:
        return win.drive[0] + ":" + "".join(f"{p}:" for p in win.parts[1:])
    parts = [p for p in PurePosixPath(text).parts if p != "/"]
    return "".join(f"{p}:" for p in parts)


def _server_gone(exc: BaseException) -> bool:
    code = getattr(exc, "hresult", None)
    if code is None and exc.args and isinstance(exc.args[0], int):
        code = exc.args[0]
    return code == SERVER_GONE


class _IgorLink:
    """One daemon thread owns the COM object; every call is waited for at most a timeout."""

    def __init__(self, connect: Callable[[], Any], com: bool) -> None:
        self._connect = connect
        self._com = com
        self._app = None
        self._jobs: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._serve, name="nullspot-igor", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        dead: BaseException | None = None
        if self._com:  # pragma: no cover - Windows only
            try:
                import pythoncom

                pythoncom.CoInitialize()
            except Exception as exc:  # every call then fails with this reason instead of timing out
                dead = InstrumentError(f"cannot start COM in the Igor thread ({type(exc).__name__}: {exc}); {NEEDS}")
        try:
            while True:
                job = self._jobs.get()
                if job is None:
                    return
                fn, fut = job
                if not fut.set_running_or_notify_cancel():
                    continue
                try:
                    if dead is not None:
                        raise dead
                    fut.set_result(self._run(fn))
                except BaseException as exc:  # handed to the caller
                    fut.set_exception(exc)
        finally:
            self._app = None
            if self._com and dead is None:  # pragma: no cover - Windows only
                pythoncom.CoUninitialize()

    def _run(self, fn):
        if self._app is None:
            self._app = self._connect()
        try:
            return fn(self._app)
        except Exception as exc:
            if not _server_gone(exc):
                raise
            self._app = self._connect()  # the server went away: reconnect once
            return fn(self._app)

    def call(self, what: str, fn: Callable[[Any], Any], timeout_s: float):
        fut: Future = Future()
        self._jobs.put((fn, fut))
        try:
            return fut.result(timeout_s)
        except FutureTimeout:
            raise InstrumentError(f"Igor did not answer {what} within {timeout_s:g} s") from None
        except InstrumentError:
            raise
        except Exception as exc:
            raise InstrumentError(f"Igor failed on {what}: {type(exc).__name__}: {exc}") from exc

    def stop(self) -> None:
        self._jobs.put(None)


def _dispatch(progid: str) -> Callable[[], Any]:
    def connect():  # pragma: no cover - Windows only
        try:
            import win32com.client
        except ImportError:
            raise InstrumentError(NEEDS) from None
        return win32com.client.Dispatch(progid)

    return connect


class AsylumInstrument:
    """The :class:`Instrument` protocol on an Asylum microscope driven through Igor Pro.

    ``igor``: an object with Igor's automation interface (a test fake); None connects to the COM
    server ``config.progid`` with pywin32. Settings: ``config`` (:class:`AsylumConfig`) and/or its
    fields as keywords; ``commands`` (:class:`IgorCommands`). ``sleep``/``clock`` default to
    :func:`time.sleep`/:func:`time.monotonic` (tests pass a simulated clock).
    """

    def __init__(self, igor: Any = None, *, config: AsylumConfig | None = None, commands: IgorCommands | None = None,
                 sleep: Callable[[float], None] | None = None, clock: Callable[[], float] | None = None,
                 **settings: Any) -> None:
        config = config or AsylumConfig()
        if settings:
            known = {f.name for f in fields(AsylumConfig)}
            bad = sorted(set(settings) - known)
            if bad:
                raise ParameterError(f"unknown Asylum setting(s) {', '.join(bad)}; known: {', '.join(sorted(known))}")
            config = replace(config, **settings)
        self.config = config
        self.commands = commands or IgorCommands()
        self._igor = igor
        self._sleep = sleep or time.sleep
        self._clock = clock or time.monotonic
        self._link: _IgorLink | None = None
        self._rows: dict[str, int] | None = None
        self._position_um = float(config.start_position_um)
        self._load_nn: float | None = None
        self._k = self._invols = math.nan
        self._setpoint_v: float | None = None
        self._engaged = False
        self._fault: str | None = None
        self._closed = False
        self._tunes = 0
        self._save_dir: Path | None = None
        self._own_save_dir = False

    # -- protocol attributes ----------------------------------------------------------------------
    @property
    def stage_resolution_um(self) -> float:
        """Smallest laser-stage step (µm) from the settings."""
        return self.config.stage_resolution_um

    @property
    def dc_bias_v(self) -> float:
        """The DC tip bias (V) applied once at start."""
        return self.config.bias_v

    @property
    def position_um(self) -> float:
        """The tracked absolute laser position (stage coordinate, µm)."""
        return self._position_um

    # -- connection, bias, faults -----------------------------------------------------------------
    def open(self) -> "AsylumInstrument":
        """Connect, create the save folder and apply the DC bias (once). Idempotent."""
        if self._closed:
            raise InstrumentError("this Asylum driver was closed; create a new one")
        if self._link is not None:
            return self
        igor = self._igor
        if igor is None:
            ok, why = AsylumEntrypoint().available()
            if not ok:
                raise InstrumentError(why)
        self._link = _IgorLink((lambda: igor) if igor is not None else _dispatch(self.config.progid), com=igor is None)
        self._own_save_dir = self.config.save_dir is None  # a temporary folder, removed on close
        folder = self.config.save_dir or tempfile.mkdtemp(prefix="nullspot-asylum-")
        self._save_dir = Path(folder)
        self._save_dir.mkdir(parents=True, exist_ok=True)
        try:
            self._execute(self.commands.bias.format(volts=_num(self.config.bias_v)))
        except BaseException as exc:
            self._on_error(exc)
            raise
        return self

    def __enter__(self) -> "AsylumInstrument":
        return self.open()

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        """Bias to 0 V, withdraw, disconnect. Idempotent; raises if the bias could not be reset."""
        if self._closed:
            return
        self._closed = True
        if self._link is None:
            return
        try:
            if self._fault is None:  # after an error the reset has been done (or reported) already
                self._reset()
        finally:
            self._link.stop()
            if self._own_save_dir:  # the workflow has copied what it keeps into the run folder
                shutil.rmtree(self._save_dir, ignore_errors=True)

    def _reset(self) -> None:
        """Bias to 0 V, then withdraw; each step tried even if the other fails."""
        problems = []
        for cmd in (self.commands.bias.format(volts=_num(0.0)), self.commands.withdraw):
            try:
                self._execute(cmd, self.config.safety_timeout_s)
            except InstrumentError as exc:
                problems.append(str(exc))
        self._engaged = False
        if problems:
            raise InstrumentError("could not make the instrument safe (" + "; ".join(problems)
                                  + "): switch the bias output off and withdraw the tip by hand")

    def _on_error(self, exc: BaseException) -> None:
        if self._fault is not None:
            return
        self._fault = f"{type(exc).__name__}: {exc}"
        try:
            self._reset()
        except InstrumentError as reset_exc:
            raise InstrumentError(f"{exc}; {reset_exc}") from exc

    def _ready(self) -> None:
        if self._closed:
            raise InstrumentError("this Asylum driver was closed; create a new one")
        if self._fault is not None:
            raise InstrumentError(f"the Asylum driver stopped after an error ({self._fault}); the bias was reset "
                                  "to 0 V and the tip withdrawn; open a new driver to continue")
        self.open()

    def _guarded(self, action: Callable[[], Any]):
        self._ready()
        try:
            return action()
        except BaseException as exc:
            self._on_error(exc)
            raise

    # -- Igor calls -------------------------------------------------------------------------------
    def _call(self, what: str, fn: Callable[[Any], Any], timeout_s: float | None = None):
        assert self._link is not None
        return self._link.call(what, fn, self.config.command_timeout_s if timeout_s is None else timeout_s)

    def _execute(self, cmd: str, timeout_s: float | None = None) -> None:
        rc = self._call(cmd, lambda app: app.Execute(cmd), timeout_s)
        if isinstance(rc, int) and not isinstance(rc, bool) and rc != 0:
            raise InstrumentError(f"Igor reported error {rc} for {cmd}")

    def _variable(self, name: str) -> float:
        c = self.commands
        where = f"{c.variables_folder}:{c.variables_wave}"

        def read(app):
            wave = app.DataFolder(c.variables_folder).Wave(c.variables_wave)
            if self._rows is None:
                rows = int(wave.GetDimensions()[1])
                self._rows = {str(wave.DimensionLabel(0, i, 0)).lower(): i for i in range(rows)}
            if name.lower() not in self._rows:
                raise InstrumentError(f"{where} has no row labelled {name!r}")
            return float(wave.GetNumericWavePointValue(self._rows[name.lower()]))

        return self._call(f"read {name} from {where}", read)

    def _wave(self, folder: str, name: str) -> np.ndarray:
        fp64 = self.commands.fp64

        def read(app):
            return np.asarray(app.DataFolder(folder).Wave(name).GetNumericWaveData(fp64), float).ravel()

        return self._call(f"read wave {folder}:{name}", read)

    def _rows_of(self, folder: str, name: str) -> int:
        return self._call(f"read the size of {folder}:{name}",
                          lambda app: int(app.DataFolder(folder).Wave(name).GetDimensions()[1]))

    def _wait_for_file(self, path: Path, timeout_s: float, what: str) -> None:
        """Poll until ``path`` exists and its size has stopped changing."""
        deadline = self._clock() + timeout_s
        last = -1
        while True:
            size = path.stat().st_size if path.exists() else -1
            if size > 0 and size == last:
                return
            last = size
            if self._clock() >= deadline:
                raise InstrumentError(f"{what}: {path.name} did not appear in {path.parent} within {timeout_s:g} s")
            self._sleep(self.config.poll_s)

    # -- protocol ---------------------------------------------------------------------------------
    def check_position(self, position_um: float) -> None:
        """Raise the error :meth:`move_laser` would raise for ``position_um``, without moving."""
        lo, hi = self.config.travel_um
        if not (isinstance(position_um, (int, float)) and math.isfinite(position_um) and lo <= position_um <= hi):
            shown = f"{float(position_um):g}" if isinstance(position_um, (int, float)) else repr(position_um)
            raise ParameterError(f"laser position {shown} µm is outside the stage travel {lo:g} … {hi:g} µm "
                                 "(travel_um)")

    def set_load(self, load_nn: float) -> None:
        """Setpoint volts = load / (k · InvOLS), engage (or follow, if engaged), settle, read back."""
        mx = self.config.max_load_nn
        if not (isinstance(load_nn, (int, float)) and math.isfinite(load_nn) and 0 < load_nn <= mx):
            shown = f"{float(load_nn):g}" if isinstance(load_nn, (int, float)) else repr(load_nn)
            raise ParameterError(f"load {shown} nN is outside 0 < load ≤ {mx:g} nN (max_load_nn)")

        def run():
            self._write_setpoint(float(load_nn))
            self._settle_engaged()

        self._guarded(run)

    def _write_setpoint(self, load_nn: float) -> None:
        """Read k and InvOLS, write the setpoint volts = load / (k · InvOLS).

        Called again after every laser move: with optical-lever detection the InvOLS depends on
        where the spot sits, so a lab that recalibrates it per position keeps the load constant
        (the real sweeps' logs show the setpoint following the InvOLS).
        """
        c = self.commands
        k, inv = self._variable(c.spring_constant), self._variable(c.invols)
        for name, v, unit in ((c.spring_constant, k, "N/m"), (c.invols, inv, "m/V")):
            if not (math.isfinite(v) and v > 0):
                raise InstrumentError(f"{name} reads {v!r} {unit}: calibrate the lever (InvOLS from a force "
                                      "curve, k from a thermal tune) before setting a load")
        volts = load_nn * 1e-9 / (k * inv)
        if abs(volts) > self.config.max_setpoint_v:
            raise InstrumentError(f"{load_nn:g} nN needs a deflection setpoint of {volts:.3g} V with k = {k:.4g} N/m "
                                  f"and InvOLS = {inv:.4g} m/V, beyond ±{self.config.max_setpoint_v:g} V")
        self._execute(c.pv(c.setpoint, volts))
        self._k, self._invols = k, inv
        self._load_nn, self._setpoint_v = load_nn, volts

    def _settle_engaged(self) -> None:
        c = self.commands
        if not self._engaged:
            self._execute(c.engage)
            self._engaged = True
        self._sleep(self.config.settle_s)
        back = self._variable(c.setpoint)
        if not (math.isfinite(back) and abs(back - self._setpoint_v) <= self.config.setpoint_rtol * abs(self._setpoint_v)):
            raise InstrumentError(f"{c.setpoint} reads back {back!r} V after {c.engage}, {self._setpoint_v:.6g} V "
                                  "was written")

    def move_laser(self, position_um: float) -> None:
        """Withdraw, move by the difference to the tracked position, re-engage at the load."""
        self.check_position(position_um)

        def run():
            c = self.commands
            dx = float(position_um) - self._position_um
            if dx == 0.0:
                return
            self._execute(c.withdraw)
            self._engaged = False
            self._execute(c.laser_move.format(dx_um=_num(dx), dy_um=_num(0.0)))
            self._position_um = float(position_um)
            self._sleep(self.config.laser_settle_s)
            if self._load_nn is not None:  # back at the load, with the InvOLS of the new spot position
                self._write_setpoint(self._load_nn)
                self._settle_engaged()

        self._guarded(run)

    def acquire_tune(self, f_start_hz: float, f_stop_hz: float, points: int, drive_v: float | None = None) -> TuneData:
        """One tune in a fixed window; waves checked, saved by Igor as Igor text (``source_file``)."""
        if not (math.isfinite(f_start_hz) and math.isfinite(f_stop_hz) and 0 < f_start_hz < f_stop_hz):
            raise ParameterError(f"a tune needs 0 < f_start < f_stop, got {f_start_hz!r}, {f_stop_hz!r} Hz")
        if int(points) != points or points < 3:
            raise ParameterError(f"a tune needs an integer number of points ≥ 3, got {points!r}")
        if drive_v is not None and not (math.isfinite(drive_v) and 0 < drive_v <= 10):
            raise ParameterError(f"drive amplitude must lie in (0, 10] V, got {drive_v!r}")
        return self._guarded(lambda: self._tune(float(f_start_hz), float(f_stop_hz), int(points), drive_v))

    def _tune(self, f_start: float, f_stop: float, points: int, drive_v: float | None) -> TuneData:
        c = self.commands
        if not self._engaged:
            raise InstrumentError("acquire_tune needs the tip engaged: set_load first")
        self._execute(c.pv(c.tune_center, 0.5 * (f_start + f_stop)))
        self._execute(c.pv(c.tune_width, f_stop - f_start))
        self._execute(c.pv(c.tune_points, points))
        if drive_v is not None:
            self._execute(c.pv(c.drive_amplitude, drive_v))
        folder, names = c.tune_folder, (c.tune_frequency, c.tune_phase, c.tune_amplitude)
        self._execute(c.clear_wave.format(folder=folder, wave=c.tune_amplitude))
        self._execute(c.tune_once)
        deadline = self._clock() + self.config.tune_timeout_s
        while True:  # complete when the three waves have one length and the amplitude is finite again
            sizes = [self._rows_of(folder, n) for n in names]
            if len(set(sizes)) == 1 and sizes[0] >= 3:
                amp = self._wave(folder, c.tune_amplitude)
                if np.all(np.isfinite(amp)):
                    break
            if self._clock() >= deadline:
                raise InstrumentError(f"{c.tune_once} gave no complete tune within {self.config.tune_timeout_s:g} s "
                                      f"(wave sizes {dict(zip(names, sizes))}, {c.tune_amplitude} not yet finite)")
            self._sleep(self.config.poll_s)
        freq, phase = self._wave(folder, c.tune_frequency), self._wave(folder, c.tune_phase)
        if not (freq.size == phase.size == amp.size):
            raise InstrumentError(f"{c.tune_once}: waves {names} have sizes {freq.size}, {phase.size}, {amp.size}")
        bad = [n for n, w in zip(names, (freq, phase, amp)) if not np.all(np.isfinite(w))]
        if bad:
            raise InstrumentError(f"{c.tune_once}: non-finite values in {', '.join(bad)}")
        step = (f_stop - f_start) / max(points - 1, 1)
        if np.any(np.diff(freq) <= 0) or abs(freq[0] - f_start) > step or abs(freq[-1] - f_stop) > step:
            raise InstrumentError(f"{c.tune_once} swept {freq[0]:.6g}–{freq[-1]:.6g} Hz, not the requested fixed window "
                                  f"{f_start:.6g}–{f_stop:.6g} Hz (is auto-centring on?)")
        path = self._save_tune(names)
        meta = {"InvOLS": self._invols, "SpringConstant": self._k, "DeflectionSetpointVolts": self._setpoint_v,
                "DeflectionSetpointNewtons": self._load_nn * 1e-9, "LaserPositionUm": self._position_um,
                "DCBias": self.config.bias_v, "Instrument": "Asylum Research via Igor Pro automation"}
        return TuneData(freq, amp, phase, meta, source_file=path)

    def _save_tune(self, names: tuple[str, str, str]) -> Path:
        c = self.commands
        self._tunes += 1
        path = self._save_dir / f"nullspot_tune_{self._tunes:04d}.txt"
        self._execute(c.set_data_folder.format(folder=c.tune_folder))
        try:
            self._execute(c.new_path.format(name=c.tune_path_name, path=igor_path(self._save_dir)))
            self._execute(c.save_tune.format(path_name=c.tune_path_name, waves=", ".join(names), file=path.name))
        finally:
            self._execute(c.set_data_folder.format(folder=c.root_folder))
        self._wait_for_file(path, self.config.command_timeout_s, c.save_tune.split()[0])
        return path

    def acquire_image(self, scan_size_m: float, lines: int, points: int) -> ImageData:
        """Scan size/lines/points, one frame, wait for Igor's .ibw; its trace/retrace layers."""
        if not (math.isfinite(scan_size_m) and 0 < scan_size_m <= self.config.max_scan_m):
            raise ParameterError(f"scan size must lie in (0, {self.config.max_scan_m * 1e6:g}] µm, got "
                                 f"{scan_size_m * 1e6 if math.isfinite(scan_size_m) else scan_size_m!r} µm")
        if int(lines) != lines or lines < 2 or int(points) != points or points < 8:
            raise ParameterError(f"an image needs ≥ 2 lines and ≥ 8 points per line, got {lines!r} × {points!r}")
        return self._guarded(lambda: self._image(float(scan_size_m), int(lines), int(points)))

    def _image(self, scan_size_m: float, lines: int, points: int) -> ImageData:
        from ..experiment.io import read_ibw

        c = self.commands
        if not self._engaged:
            raise InstrumentError("acquire_image needs the tip engaged: set_load first")
        self._execute(c.pv(c.scan_size, scan_size_m))
        self._execute(c.pv(c.scan_lines, lines))
        self._execute(c.pv(c.scan_points, points))
        self._execute(c.new_path.format(name=c.image_path_name, path=igor_path(self._save_dir)))
        self._execute(c.base_name.format(name=self.config.image_base_name))
        self._execute(c.check_suffix)
        suffix = int(round(self._variable(c.base_suffix)))
        path = self._save_dir / c.image_file.format(base=self.config.image_base_name, suffix=suffix)
        self._execute(c.start_frame)
        self._wait_for_file(path, self.config.image_timeout_s, c.start_frame)
        self._execute(c.stop_scan)
        ds = read_ibw(path)
        layers = {n: np.asarray(ds[n].values) for n in ds.data_vars if str(n).endswith(("Trace", "Retrace"))}
        if not layers:
            raise InstrumentError(f"{path.name} has no trace/retrace layers (layers: {', '.join(map(str, ds.data_vars))})")
        meta = {"InvOLS": ds.attrs["note"].get("InvOLS"), "DeflectionSetpointVolts": self._setpoint_v,
                "LaserPositionUm": self._position_um, "DCBias": self.config.bias_v,
                "Instrument": "Asylum Research via Igor Pro automation"}
        return ImageData(layers, float(ds.attrs["scan_size_m"]), meta, source_file=path)


def load_settings(path: str | Path) -> tuple[AsylumConfig, IgorCommands]:
    """A settings TOML: top-level :class:`AsylumConfig` fields, a ``[commands]`` table of
    :class:`IgorCommands` fields (e.g. ``bias = 'td_wv("ARC.Output.A", {volts})'``)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"cannot read the Asylum settings {p}: {exc}") from None
    cmds = doc.pop("commands", {})
    known_cfg, known_cmd = {f.name for f in fields(AsylumConfig)}, {f.name for f in fields(IgorCommands)}
    for where, given, known in ((p.name, doc, known_cfg), (f"{p.name} [commands]", cmds, known_cmd)):
        bad = sorted(set(given) - known)
        if bad:
            raise ParameterError(f"{where}: unknown key(s) {', '.join(bad)}; known: {', '.join(sorted(known))}")
    if "travel_um" in doc:
        doc["travel_um"] = tuple(doc["travel_um"])
    return AsylumConfig(**doc), IgorCommands(**cmds)


class AsylumEntrypoint(InstrumentEntrypoint):
    """``--instrument asylum[:SETTINGS.toml]`` (options: ``progid``)."""

    description = "Asylum Research MFP-3D/Cypher/Vero via Igor Pro's COM automation server (Windows)"
    usage = "asylum[:SETTINGS.toml] [--igor-progid IgorPro.Application]"

    def available(self) -> tuple[bool, str]:
        """(usable here, why not): needs Windows and pywin32 (the ``asylum`` extra)."""
        if sys.platform != "win32":
            return False, NEEDS
        try:
            import win32com.client  # noqa: F401
        except ImportError:
            return False, 'pywin32 is not installed (pip install "nullspot[asylum]")'
        return True, ""

    def open(self, target: str | None = None, *, progid: str | None = None, **options: Any) -> AsylumInstrument:
        """An :class:`AsylumInstrument` from a settings TOML ``target`` (optional) and an Igor ``progid``."""
        config, commands = load_settings(target) if target else (AsylumConfig(), IgorCommands())
        if progid is not None:
            config = replace(config, progid=progid)
        return AsylumInstrument(config=config, commands=commands, **options)
