"""A fake Igor Pro automation server with an Asylum microscope behind it, for tests and dry runs.

:class:`FakeIgor` has the interface of Igor's COM object as the driver uses it (``Execute``,
``DataFolder(path).Wave(name)`` with ``GetDimensions`` / ``GetNumericWavePointValue`` /
``GetNumericWaveData`` / ``DimensionLabel``, ``DataFolder(path).Variable(name)``) and keeps the
microscope's state: master variables (spring constant, InvOLS, setpoint, tune window, scan size…),
engaged or withdrawn, laser position, DC bias. It *parses* every command string it receives —
an unknown or malformed command fails as it would in Igor — and serves tunes and PFM frames
computed by a :class:`~nullspot.instrument.VirtualInstrument` at the load the setpoint implies
(load = V · k · InvOLS) and at the laser position the relative moves add up to. ``Save/T`` writes
the Igor-text tune and a frame writes ``<BaseName><suffix>.ibw`` into the folders given by
``NewPath``, like Igor does.

Hardware abuse is recorded in ``violations`` (a laser move while engaged, a frame while withdrawn).
Fault injection: ``hang`` (a command prefix → seconds to block, ``math.inf`` for ever),
``fail`` (a prefix → Igor error), ``server_gone`` (prefixes whose next call raises the COM
"server went away" error once), ``tune_lag_reads`` (the tune's waves only fill after that many reads).

Dry run of the whole Asylum driver on it: ``python -m tests.instrument.fake_igor OUT_DIR``.
"""

from __future__ import annotations

import math
import re
import sys
import threading
from pathlib import Path

import numpy as np

from nullspot.experiment.io import write_ibw, write_tune
from nullspot.instrument.virtual import VirtualInstrument

SERVER_GONE = -2147023174
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


class FakeIgorError(Exception):
    """What Igor reports for a command it cannot run."""


class ServerGone(Exception):
    """The COM error pywin32 raises when the automation server went away."""

    def __init__(self) -> None:
        super().__init__(SERVER_GONE, "The RPC server is unavailable.", None, None)
        self.hresult = SERVER_GONE


def local_path(igor: str) -> Path:
    """Inverse of the driver's Igor path: ``C:Data:run:`` → ``C:\\Data\\run``, ``tmp:run:`` → ``/tmp/run``."""
    parts = [p for p in igor.split(":") if p]
    if parts and len(parts[0]) == 1 and parts[0].isalpha():
        return Path(parts[0] + ":\\" + "\\".join(parts[1:]))
    return Path("/" + "/".join(parts))


class FakeWave:
    """An Igor wave: numeric data (column-major like Igor), optional row labels."""

    def __init__(self, owner: "FakeIgor", data, labels=None, key: str = "") -> None:
        self.owner, self.data, self.labels, self.key = owner, np.asarray(data, float), labels, key

    def _touch(self, call: str):
        self.owner._com_call(f"{self.key}.{call}")
        self.owner._on_read(self.key)

    def GetDimensions(self):
        self._touch("GetDimensions")
        shape = self.data.shape + (0,) * (4 - self.data.ndim)
        return (4, *shape)

    def GetNumericWavePointValue(self, index):
        self._touch("GetNumericWavePointValue")
        return float(self.data.ravel(order="F")[int(index)])

    def GetNumericWaveData(self, kind):
        self._touch("GetNumericWaveData")
        if kind != 4:
            raise FakeIgorError(f"GetNumericWaveData: unsupported type {kind}")
        return tuple(self.data.ravel(order="F").tolist())

    def DimensionLabel(self, dim, index, flags=0):
        self._touch("DimensionLabel")
        return self.labels[int(index)] if dim == 0 and self.labels else ""


class FakeVariable:
    def __init__(self, value) -> None:
        self.value = value

    def GetNumericValue(self):
        return float(self.value)

    def GetStringValue(self):
        return str(self.value)


class FakeFolder:
    def __init__(self, owner: "FakeIgor", path: str) -> None:
        self.owner, self.path = owner, path.rstrip(":").lower()

    def Wave(self, name):
        key = f"{self.path}:{name.lower()}"
        self.owner._com_call(f"{key}.Wave")
        if key == self.owner.VARIABLES:
            return FakeWave(self.owner, np.array(list(self.owner.variables.values()), float)[:, None],
                            list(self.owner.variables), key)
        if key not in self.owner.waves:
            raise FakeIgorError(f"no wave {name} in {self.path}")
        return FakeWave(self.owner, self.owner.waves[key], key=key)

    def Variable(self, name):
        if name not in self.owner.variables:
            raise FakeIgorError(f"no variable {name} in {self.path}")
        return FakeVariable(self.owner.variables[name])


class FakeIgor:
    """Igor Pro + Asylum software + microscope, backed by a virtual instrument."""

    VARIABLES = "root:packages:mfp3d:main:variables:mastervariableswave"
    TUNE = "root:packages:mfp3d:tune"

    def __init__(self, virtual: VirtualInstrument | None = None, *, spring_constant: float | None = None,
                 invols: float | None = None, invols_along_lever=None, hang: dict | None = None,
                 fail: dict | None = None, server_gone: tuple[str, ...] = (), tune_lag_reads: int = 0) -> None:
        self.virtual = virtual or VirtualInstrument()
        cfg = self.virtual.config
        # the InvOLS variable as calibrated at the current spot position (an optical lever's
        # sensitivity moves with the spot): a function of the laser position, the virtual
        # instrument's own one when it has it, else constant
        self.invols_along_lever = invols_along_lever or (None if invols is not None else getattr(self.virtual, "invols_at", None))
        self.variables: dict[str, float] = {
            "SpringConstant": cfg.probe.spring_constant if spring_constant is None else spring_constant,
            "InvOLS": cfg.invols_m_per_v if invols is None else invols,
            "DeflectionSetpointVolts": 0.0, "DriveFrequency": 300e3, "SweepWidth": 100e3, "SweepPoints": 500,
            "DriveAmplitude": cfg.ac_voltage, "ScanSize": 20e-6, "ScanLines": 256, "ScanPoints": 256,
            "BaseSuffix": 0,
        }
        self.waves: dict[str, np.ndarray] = {f"{self.TUNE}:{n}": np.zeros(0) for n in ("frequency", "phase", "amp")}
        self.commands: list[str] = []  # every Execute string, in order
        self.calls: list[str] = []  # every call (Execute and object methods)
        self.violations: list[str] = []
        self.engaged = False
        self.laser_um = 0.0
        if self.invols_along_lever is not None:
            self.variables["InvOLS"] = float(self.invols_along_lever(self.laser_um))
        self.bias_v = 0.0
        self.scanning = False
        self.folder = "root"
        self.paths: dict[str, Path] = {}
        self.base_name = "Image"
        self.hang = dict(hang or {})
        self.fail = dict(fail or {})
        self.server_gone = list(server_gone)
        self.tune_lag_reads = tune_lag_reads
        self._pending: tuple[int, dict] | None = None
        self.released = threading.Event()  # set it to end every hang at once

    # -- automation interface ---------------------------------------------------------------------
    def Execute(self, cmd: str):
        self._com_call(cmd)
        self.commands.append(cmd)
        for prefix, seconds in self.hang.items():
            if cmd.startswith(prefix):
                self.released.wait(None if math.isinf(seconds) else seconds)
        for prefix, message in self.fail.items():
            if cmd.startswith(prefix):
                raise FakeIgorError(message)
        self._run(cmd.strip())
        return 0

    def DataFolder(self, path: str) -> FakeFolder:
        self._com_call(f"DataFolder({path})")
        return FakeFolder(self, path)

    # -- bookkeeping ------------------------------------------------------------------------------
    def _com_call(self, what: str) -> None:
        self.calls.append(what)
        for i, prefix in enumerate(self.server_gone):
            if what.startswith(prefix):
                del self.server_gone[i]
                raise ServerGone()

    def _on_read(self, key: str) -> None:
        if self._pending is not None and key.startswith(self.TUNE):
            left, data = self._pending
            if left <= 1:
                self.waves.update(data)
                self._pending = None
            else:
                self._pending = (left - 1, data)

    @property
    def load_nn(self) -> float:
        v = self.variables
        return v["DeflectionSetpointVolts"] * v["SpringConstant"] * v["InvOLS"] * 1e9

    # -- the Igor command language the driver uses ------------------------------------------------
    def _run(self, cmd: str) -> None:
        v = self.variables
        if m := re.fullmatch(rf'PV\("(\w+)",\s*({_NUM})\)', cmd):
            name, value = m.group(1), float(m.group(2))
            if name not in v:
                raise FakeIgorError(f"PV: no master variable {name}")
            v[name] = value
        elif cmd == 'SimpleEngageMe("")':
            if v["DeflectionSetpointVolts"] <= 0:
                self.violations.append("engaged with a non-positive setpoint")
            self.engaged = True
        elif cmd == 'DoScanFunc("StopEngageButton")':
            self.engaged = False
            self.scanning = False
        elif m := re.fullmatch(rf"DoLDMove\(({_NUM}),\s*({_NUM})\)", cmd):
            if self.engaged:
                self.violations.append(f"laser moved while engaged: {cmd}")
            self.laser_um += float(m.group(1))
            if self.invols_along_lever is not None:
                v["InvOLS"] = float(self.invols_along_lever(self.laser_um))
        elif m := re.fullmatch(r"(root(?::\w+)+):(\w+)\s*=\s*NaN", cmd, flags=re.I):
            key = f"{m.group(1).lower()}:{m.group(2).lower()}"
            if key not in self.waves:
                raise FakeIgorError(f"unknown wave {m.group(1)}:{m.group(2)}")
            self.waves[key] = np.full(max(self.waves[key].size, 1), np.nan)
        elif cmd == 'CanttuneFunc("DoTuneOnceButton")':
            self._tune()
        elif m := re.fullmatch(r"SetDataFolder\s+(root(?::\w+)*):?", cmd, flags=re.I):
            self.folder = m.group(1).lower()
        elif m := re.fullmatch(r'NewPath/O\s+(\w+)\s+"([^"]*)"', cmd):
            p = local_path(m.group(2))
            if not p.is_dir():
                raise FakeIgorError(f"NewPath: folder {m.group(2)} does not exist")
            self.paths[m.group(1)] = p
        elif m := re.fullmatch(r'Save/T/O/P=(\w+)\s+(\w+(?:\s*,\s*\w+)*)\s+as\s+"([^"]+)"', cmd):
            self._save_text(m.group(1), [w.strip() for w in m.group(2).split(",")], m.group(3))
        elif m := re.fullmatch(r'root:Packages:MFP3D:Main:Variables:BaseName\s*=\s*"(\w*)"', cmd, flags=re.I):
            self.base_name = m.group(1)
        elif cmd == "ARCheckSuffix()":
            folder = self.paths.get("SaveImage")
            while folder is not None and (folder / self._frame_name()).exists():
                v["BaseSuffix"] += 1
        elif cmd == 'DoScanFunc("DoScan_0")':
            self._frame()
        elif cmd == 'DoScanFunc("StopScan_0")':
            self.scanning = False
        elif m := re.fullmatch(rf'td_wv\("Cypher\.Output\.A",\s*({_NUM})\)', cmd):
            self.bias_v = float(m.group(1))
        else:
            raise FakeIgorError(f"syntax error or unknown command: {cmd}")

    def _window(self) -> np.ndarray:
        v = self.variables
        c, w, n = v["DriveFrequency"], v["SweepWidth"], int(v["SweepPoints"])
        return np.linspace(c - w / 2, c + w / 2, n)

    def _tune(self) -> None:
        f = self._window()
        vi = self.virtual
        if self.engaged:
            vi.set_load(self.load_nn)
            vi.move_laser(self.laser_um)
            t = vi.acquire_tune(float(f[0]), float(f[-1]), f.size, None)
            amp, phase = t.amplitude_v, t.phase_deg
        else:  # a free lever far from this window: detector noise only
            rng = np.random.default_rng(len(self.commands))
            amp, phase = 1e-4 * np.abs(rng.standard_normal(f.size)), rng.uniform(-180, 180, f.size)
        data = {f"{self.TUNE}:frequency": f, f"{self.TUNE}:phase": phase, f"{self.TUNE}:amp": amp}
        if self.tune_lag_reads:
            self._pending = (self.tune_lag_reads, data)
        else:
            self.waves.update(data)

    def _save_text(self, path_name: str, waves: list[str], file: str) -> None:
        if path_name not in self.paths:
            raise FakeIgorError(f"Save: no symbolic path {path_name}")
        if self.folder != self.TUNE:
            raise FakeIgorError(f"Save: waves {waves} are not in the current data folder {self.folder}")
        if [w.lower() for w in waves] != ["frequency", "phase", "amp"]:
            raise FakeIgorError(f"Save: this fake saves Frequency, Phase, Amp, not {waves}")
        note = {k: val for k, val in self.variables.items()}
        write_tune(self.paths[path_name] / file, self.waves[f"{self.TUNE}:frequency"],
                   self.waves[f"{self.TUNE}:amp"], self.waves[f"{self.TUNE}:phase"], note=note)

    def _frame_name(self) -> str:
        return f"{self.base_name}{int(self.variables['BaseSuffix']):04d}.ibw"

    def _frame(self) -> None:
        if "SaveImage" not in self.paths:
            raise FakeIgorError("DoScan_0: no SaveImage path")
        if not self.engaged:
            self.violations.append("frame started with the tip withdrawn")
            return
        v, vi = self.variables, self.virtual
        vi.set_load(self.load_nn)
        vi.move_laser(self.laser_um)
        img = vi.acquire_image(v["ScanSize"], int(v["ScanLines"]), int(v["ScanPoints"]))
        self.scanning = True
        write_ibw(self.paths["SaveImage"] / self._frame_name(), img.layers, scan_size_m=img.scan_size_m,
                  note={**img.metadata, "InvOLS": v["InvOLS"], "SpringConstant": v["SpringConstant"]},
                  name=self._frame_name()[:-4])
        v["BaseSuffix"] += 1


def main(argv: list[str] | None = None) -> int:
    """Dry run: the Asylum driver through the whole acquire workflow on the fake."""
    from nullspot.instrument.asylum import AsylumInstrument
    from nullspot.instrument.workflow import acquire

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m tests.instrument.fake_igor OUT_DIR", file=sys.stderr)
        return 2
    fake = FakeIgor()
    with AsylumInstrument(igor=fake, settle_s=0.0, laser_settle_s=0.0, poll_s=0.01) as inst:
        summary = acquire(inst, [1000.0], np.arange(0.0, 30.0, 3.0), args[0], image_lines=8, image_points=64)
    for cmd in fake.commands:
        print(cmd)
    print(f"acquired {summary['acquired']} positions into {summary['run']}; "
          f"hardware violations: {fake.violations or 'none'}; bias now {fake.bias_v:g} V")
    return 0 if not fake.violations else 1


if __name__ == "__main__":
    sys.exit(main())
