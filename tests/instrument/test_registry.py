"""Pluggable instruments: nullspot's own entry points, a lab's driver package found through its
own metadata (no change to nullspot), broken drivers reported, `nullspot instruments`."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from nullspot.cli import main
from nullspot.errors import ParameterError
from nullspot.instrument import InstrumentError, VirtualConfig, VirtualInstrument
from nullspot.instrument import registry
from nullspot.instrument.registry import BUILTIN, GROUP, list_instruments, open_instrument, parse_spec

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def lab_package(tmp_path, monkeypatch):
    """A lab's driver package installed on sys.path with its own dist-info (what pip would write)."""
    (tmp_path / "mylab_afm.py").write_text(textwrap.dedent('''
        from nullspot.instrument.protocol import Instrument, TuneData, ImageData
        from nullspot.instrument.registry import InstrumentEntrypoint

        class MyLabAFM(Instrument):
            def __init__(self, target):
                self.target, self.calls = target, []
            def set_load(self, load_nn): self.calls.append(("load", load_nn))
            def move_laser(self, position_um): self.calls.append(("move", position_um))
            def acquire_tune(self, f_start_hz, f_stop_hz, points, drive_v=None): raise NotImplementedError
            def acquire_image(self, scan_size_m, lines, points): raise NotImplementedError

        class MyLabEntrypoint(InstrumentEntrypoint):
            description = "the lab's own AFM"
            usage = "mylab:CONFIG"
            def open(self, target=None, **options):
                return MyLabAFM(target)

        class Incomplete(InstrumentEntrypoint):
            def open(self, target=None, **options):
                return object()
    '''))
    dist = tmp_path / "mylab_afm-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mylab-afm\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{GROUP}]\nmylab = mylab_afm:MyLabEntrypoint\n"
                                           "halfdone = mylab_afm:Incomplete\nbroken = mylab_missing_module:Entry\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    registry._entry_points.cache_clear()
    yield
    registry._entry_points.cache_clear()
    sys.modules.pop("mylab_afm", None)


def test_pyproject_registers_the_builtin_instruments():
    try:
        import tomllib
    except ImportError:  # pragma: no cover
        import tomli as tomllib
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert doc["project"]["entry-points"][GROUP] == BUILTIN
    extra = doc["project"]["optional-dependencies"]["asylum"]
    assert len(extra) == 1 and extra[0].startswith("pywin32") and "sys_platform == 'win32'" in extra[0]
    from importlib.metadata import entry_points

    installed = {ep.name: ep.value for ep in entry_points(group=GROUP)}
    assert {k: installed.get(k) for k in BUILTIN} == BUILTIN  # the installed metadata carries them


def test_parse_spec():
    assert parse_spec("virtual") == ("virtual", None)
    assert parse_spec(r"replay:C:\runs\a") == ("replay", r"C:\runs\a")
    assert parse_spec("asylum:lab.toml") == ("asylum", "lab.toml")
    with pytest.raises(ParameterError, match="NAME or NAME:TARGET"):
        parse_spec(":x")


def test_open_builtin_instruments(tmp_path):
    inst = open_instrument("virtual", config=VirtualConfig(seed=4))
    assert isinstance(inst, VirtualInstrument) and inst.config.seed == 4 and inst.stage_resolution_um == 0.1
    with pytest.raises(ParameterError, match="takes no target"):
        open_instrument("virtual:x")
    with pytest.raises(ParameterError, match="unknown instrument 'nope'"):
        open_instrument("nope")
    if sys.platform != "win32":
        with pytest.raises(InstrumentError, match="not usable here: the Asylum driver needs Windows"):
            open_instrument("asylum")


def test_a_lab_driver_registers_without_touching_nullspot(lab_package, capsys):
    inst = open_instrument("mylab:stage.cfg")
    assert type(inst).__name__ == "MyLabAFM" and inst.target == "stage.cfg"
    assert inst.stage_resolution_um == 0.1  # the protocol's default, inherited
    with pytest.raises(InstrumentError, match="lacks set_load, move_laser, acquire_tune, acquire_image"):
        open_instrument("halfdone")
    with pytest.raises(InstrumentError, match=r"'broken' \(mylab_missing_module:Entry, from mylab-afm\) failed to "
                                              r"import: ModuleNotFoundError"):
        open_instrument("broken")
    infos = {i.name: i for i in list_instruments()}
    assert infos["mylab"].usable and infos["mylab"].distribution == "mylab-afm" and infos["mylab"].usage == "mylab:CONFIG"
    assert not infos["broken"].usable and "failed to import" in infos["broken"].reason
    assert main(["instruments", "--json"]) == 0
    listed = {d["name"]: d for d in json.loads(capsys.readouterr().out)["instruments"]}
    assert {"virtual", "replay", "asylum", "mylab", "broken", "halfdone"} <= set(listed)
    assert listed["virtual"]["usable"] and listed["replay"]["usable"]
    assert main(["acquire", "--instrument", "broken", "--out", "unused"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: instrument 'broken'")


def test_cli_instruments_lists_usability(capsys):
    assert main(["instruments"]) == 0
    out = capsys.readouterr().out
    assert "virtual    usable" in out and "replay     usable" in out
    if sys.platform != "win32":
        assert "asylum     not usable here" in out and "needs Windows with Igor Pro and pywin32" in out


def test_listing_is_lazy():
    # listing imports each driver's entry module only: no pywin32 or Igor connection, no solver, no
    # xarray/pandas/scipy (start-up time is a feature)
    heavy = ("win32com", "pythoncom", "nullspot.solver", "nullspot.instrument.virtual", "xarray", "pandas", "scipy")
    code = ("import sys; from nullspot.instrument.registry import list_instruments; list_instruments(); "
            f"print([m for m in {heavy!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
