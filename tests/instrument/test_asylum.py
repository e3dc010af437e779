"""The Asylum/Igor driver against the fake Igor automation server: the command text it sends, the
sequence that protects the hardware, faults and timeouts, and a full run equal to the virtual one."""

import json
import math
import re
import sys

import numpy as np
import pytest

from nullspot.cli import main
from nullspot.errors import ParameterError
from nullspot.experiment import analyze_load, read_log, read_tune
from nullspot.instrument import Instrument, InstrumentError, VirtualConfig, VirtualInstrument, acquire
from nullspot.instrument.asylum import (AsylumConfig, AsylumEntrypoint, AsylumInstrument, IgorCommands, igor_path,
                                       load_settings)

from .fake_igor import FakeIgor, local_path

# the real 1000 nN sweep's lever (tune-file note): SpringConstant 1.4249 N/m, InvOLS 5.6551e-7 m/V,
# DeflectionSetpointVolts 1.241 V — an independent check of setpoint = load / (k · InvOLS)
REAL_K, REAL_INVOLS, REAL_SETPOINT_V = 1.4249, 5.6551e-7, 1.241
NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


class FakeClock:
    """Simulated time: sleeping advances it, so settle times and timeouts cost nothing."""

    def __init__(self):
        self.t, self.slept = 0.0, []

    def sleep(self, s):
        self.slept.append(s)
        self.t += s

    def __call__(self):
        return self.t


def driver(fake, clock=None, **settings):
    clock = clock or FakeClock()
    settings = {"settle_s": 2.0, "laser_settle_s": 0.5, "poll_s": 0.1, **settings}
    return AsylumInstrument(igor=fake, sleep=clock.sleep, clock=clock, **settings)


def values(commands, pattern):
    return [float(m.group(1)) for c in commands if (m := re.fullmatch(pattern, c))]


def assert_protective(commands):
    """Withdraw before every laser move; bias set once, back to 0 V last; no engage after that."""
    engaged = False
    for c in commands:
        if c == 'SimpleEngageMe("")':
            engaged = True
        elif c == 'DoScanFunc("StopEngageButton")':
            engaged = False
        elif c.startswith("DoLDMove("):
            assert not engaged, f"laser moved while engaged: {c}"
    bias = [i for i, c in enumerate(commands) if c.startswith("td_wv(")]
    assert bias and len([i for i in bias if values([commands[i]], rf'td_wv\("Cypher\.Output\.A", ({NUM})\)')[0] != 0]) <= 1
    assert values([commands[bias[-1]]], rf'td_wv\("Cypher\.Output\.A", ({NUM})\)') == [0.0]
    assert 'SimpleEngageMe("")' not in commands[bias[-1]:]


def test_is_an_instrument():
    inst = AsylumInstrument(igor=FakeIgor())
    assert isinstance(inst, Instrument) and inst.stage_resolution_um == 0.1


def test_setpoint_volts_from_spring_constant_and_invols():
    fake = FakeIgor(spring_constant=REAL_K, invols=REAL_INVOLS)
    clock = FakeClock()
    with driver(fake, clock) as inst:
        inst.set_load(1000.0)
    (v,) = values(fake.commands, rf'PV\("DeflectionSetpointVolts", ({NUM})\)')
    assert v == pytest.approx(1000e-9 / (REAL_K * REAL_INVOLS), rel=1e-12)
    assert v == pytest.approx(REAL_SETPOINT_V, rel=1e-3)  # the real instrument wrote 1.241 V for 1000 nN
    i = fake.commands.index(f'PV("DeflectionSetpointVolts", {v!r})')
    assert fake.commands[i + 1] == 'SimpleEngageMe("")'
    assert 2.0 in clock.slept  # the settle time, before the setpoint was read back
    assert fake.calls.index("root:packages:mfp3d:main:variables:mastervariableswave.GetNumericWavePointValue") \
        < fake.calls.index(f'PV("DeflectionSetpointVolts", {v!r})')  # k and InvOLS were read first


def test_loads_above_the_limit_are_refused_before_anything_is_sent():
    fake = FakeIgor()
    inst = driver(fake)
    with pytest.raises(ParameterError, match=r"0 < load ≤ 3000 nN \(max_load_nn\)"):
        inst.set_load(3500.0)
    with pytest.raises(ParameterError, match="load"):
        inst.set_load(-5.0)
    assert fake.commands == []
    inst = driver(fake, max_load_nn=5000.0)
    inst.set_load(3500.0)
    assert fake.engaged and fake.load_nn == pytest.approx(3500.0, rel=1e-12)
    inst.close()


def test_setpoint_that_does_not_read_back_is_an_error_and_makes_safe():
    class Clamping(FakeIgor):  # the controller clips the setpoint at 1 V
        def _run(self, cmd):
            super()._run(cmd)
            self.variables["DeflectionSetpointVolts"] = min(self.variables["DeflectionSetpointVolts"], 1.0)

    fake = Clamping(spring_constant=REAL_K, invols=REAL_INVOLS)
    inst = driver(fake, bias_v=1.5)
    with pytest.raises(InstrumentError, match="reads back 1.0 V"):
        inst.set_load(1000.0)
    assert fake.bias_v == 0.0 and not fake.engaged
    with pytest.raises(InstrumentError, match="stopped after an error"):
        inst.move_laser(1.0)
    assert not any(c.startswith("DoLDMove") for c in fake.commands)


def test_uncalibrated_lever_is_refused():
    fake = FakeIgor(invols=0.0)
    with pytest.raises(InstrumentError, match="InvOLS reads 0.0"):
        driver(fake).set_load(500.0)
    assert not any(c.startswith('PV("DeflectionSetpointVolts"') for c in fake.commands)


def test_withdraw_before_every_laser_move_and_absolute_tracking():
    fake = FakeIgor()
    clock = FakeClock()
    with driver(fake, clock, start_position_um=2.0, travel_um=(-10.0, 30.0)) as inst:
        inst.set_load(800.0)
        for p in (5.0, 12.5, 3.0, 3.0, 29.0):
            inst.move_laser(p)
            assert fake.engaged  # re-engaged at the load after each move
        assert inst.position_um == 29.0
        with pytest.raises(ParameterError, match=r"outside the stage travel -10 … 30 µm"):
            inst.move_laser(31.0)
        with pytest.raises(ParameterError, match="travel"):
            inst.check_position(float("nan"))
    dx = values(fake.commands, rf"DoLDMove\(({NUM}), 0\.0\)")
    assert dx == [3.0, 7.5, -9.5, 26.0]  # relative steps; the repeated 3.0 µm is no move at all
    assert fake.laser_um == pytest.approx(27.0)  # hardware moved by 29 − 2 from where it was parked
    for i, c in enumerate(fake.commands):
        if c.startswith("DoLDMove"):  # withdraw, move, setpoint for the new spot, engage
            assert fake.commands[i - 1] == 'DoScanFunc("StopEngageButton")'
            assert fake.commands[i + 1].startswith('PV("DeflectionSetpointVolts"')
            assert fake.commands[i + 2] == 'SimpleEngageMe("")'
    assert clock.slept.count(0.5) == 4  # laser settle after each move
    assert fake.violations == []
    assert_protective(fake.commands)


def test_bias_applied_once_and_reset_on_close():
    fake = FakeIgor()
    with driver(fake, bias_v=2.5) as inst:
        inst.set_load(500.0)
        inst.move_laser(4.0)
        assert fake.bias_v == 2.5
        assert inst.dc_bias_v == 2.5
    bias = values(fake.commands, rf'td_wv\("Cypher\.Output\.A", ({NUM})\)')
    assert bias == [2.5, 0.0] and fake.bias_v == 0.0
    assert fake.commands[-2:] == ['td_wv("Cypher.Output.A", 0.0)', 'DoScanFunc("StopEngageButton")']
    inst.close()  # idempotent
    assert len(values(fake.commands, rf'td_wv\("Cypher\.Output\.A", ({NUM})\)')) == 2
    with pytest.raises(ParameterError, match="bias_v"):
        AsylumConfig(bias_v=12.0)


def test_failed_tune_resets_bias_and_stops_the_run(tmp_path):
    fake = FakeIgor(fail={'CanttuneFunc("DoTuneOnceButton")': "tune aborted: lock-in overload"})
    inst = driver(fake, bias_v=1.0)
    with pytest.raises(InstrumentError, match=r'CanttuneFunc\("DoTuneOnceButton"\).*lock-in overload'):
        acquire(inst, [1000.0], [0.0, 2.0, 4.0], tmp_path / "run")
    assert fake.bias_v == 0.0 and not fake.engaged
    assert_protective(fake.commands)
    assert not list((tmp_path / "run").rglob("Tune_*.txt")) and not list((tmp_path / "run").rglob("*.csv"))
    with pytest.raises(InstrumentError, match="stopped after an error"):
        inst.acquire_tune(3e5, 4e5, 100)
    inst.close()


def test_timeout_becomes_an_instrument_error_naming_the_command():
    # Igor busy for 0.6 s on the tune; the driver gives up after 0.2 s, then resets the bias as soon
    # as Igor answers again (within the safety timeout)
    fake = FakeIgor(hang={'CanttuneFunc("DoTuneOnceButton")': 0.6})
    inst = driver(fake, bias_v=1.0, command_timeout_s=0.2, safety_timeout_s=10.0)
    inst.set_load(1000.0)
    with pytest.raises(InstrumentError, match=r'did not answer CanttuneFunc\("DoTuneOnceButton"\) within 0.2 s'):
        inst.acquire_tune(3e5, 4e5, 100)
    assert fake.bias_v == 0.0 and not fake.engaged
    inst.close()


def test_hung_igor_says_the_bias_could_not_be_reset():
    fake = FakeIgor(hang={'CanttuneFunc("DoTuneOnceButton")': math.inf})
    inst = driver(fake, bias_v=1.0, command_timeout_s=0.1, safety_timeout_s=0.1)
    inst.set_load(1000.0)
    try:
        with pytest.raises(InstrumentError, match=r"did not answer CanttuneFunc.*switch the bias output off .* by hand"):
            inst.acquire_tune(3e5, 4e5, 100)
    finally:
        fake.released.set()
        inst.close()


def test_reconnects_once_when_the_server_went_away():
    fake = FakeIgor(server_gone=("DataFolder",))
    with driver(fake) as inst:
        inst.set_load(500.0)  # the first variable read hits the dead server, reconnects and succeeds
    assert fake.engaged is False and fake.bias_v == 0.0
    fake = FakeIgor(server_gone=("DataFolder", "DataFolder"))
    with pytest.raises(InstrumentError, match="read SpringConstant"):
        driver(fake).set_load(500.0)


def test_tune_is_polled_until_complete_and_saved_by_igor():
    fake = FakeIgor(tune_lag_reads=7)
    clock = FakeClock()
    with driver(fake, clock) as inst:
        inst.set_load(1000.0)
        t = inst.acquire_tune(330e3, 450e3, 500)
        saved = read_tune(t.source_file)
        expected = fake.waves["root:packages:mfp3d:tune:amp"].copy()
    assert fake.commands.index("root:packages:MFP3D:Tune:Amp = NaN") < fake.commands.index('CanttuneFunc("DoTuneOnceButton")')
    assert np.array_equal(t.amplitude_v, expected) and np.all(np.isfinite(t.amplitude_v))
    assert t.frequency_hz[0] == pytest.approx(330e3, rel=1e-12) and t.frequency_hz[-1] == pytest.approx(450e3, rel=1e-12)
    np.testing.assert_array_equal(saved["amplitude"].values, t.amplitude_v)  # Igor's own file holds the same tune
    np.testing.assert_array_equal(saved["phase"].values, t.phase_deg)
    assert saved.attrs["note"]["InvOLS"] == fake.variables["InvOLS"]
    assert t.metadata["DeflectionSetpointVolts"] == pytest.approx(1000e-9 / (fake.variables["SpringConstant"]
                                                                             * fake.variables["InvOLS"]))
    assert clock.slept.count(0.1) >= 3  # it waited for the waves
    assert not t.source_file.exists()  # the temporary save folder is removed on close
    assert values(fake.commands, rf'PV\("SweepPoints", ({NUM})\)') == [500.0]


def test_tune_that_never_completes_or_moves_its_window_is_an_error():
    class Dead(FakeIgor):
        def _tune(self):
            pass

    inst = driver(Dead(), tune_timeout_s=3.0)
    inst.set_load(1000.0)
    with pytest.raises(InstrumentError, match="gave no complete tune within 3 s"):
        inst.acquire_tune(3e5, 4e5, 100)

    class AutoCentring(FakeIgor):
        def _window(self):
            return super()._window() + 5e3

    inst = driver(AutoCentring())
    inst.set_load(1000.0)
    with pytest.raises(InstrumentError, match="not the requested fixed window"):
        inst.acquire_tune(3e5, 4e5, 100)
    with pytest.raises(ParameterError, match="f_start < f_stop"):
        driver(FakeIgor()).acquire_tune(4e5, 3e5, 100)


def test_tune_needs_the_tip_engaged():
    inst = driver(FakeIgor())
    with pytest.raises(InstrumentError, match="needs the tip engaged"):
        inst.acquire_tune(3e5, 4e5, 100)


def test_image_waits_for_the_saved_frame_with_a_timeout():
    fake = FakeIgor()
    with driver(fake) as inst:
        inst.set_load(1000.0)
        img = inst.acquire_image(5e-6, 4, 32)
        assert set(img.layers) == {"AmplitudeTrace", "AmplitudeRetrace", "PhaseTrace", "PhaseRetrace"}
        assert img.layers["PhaseTrace"].shape == (4, 32) and img.scan_size_m == pytest.approx(5e-6)
        assert img.source_file.name == "nullspotPFM0000.ibw"
        img2 = inst.acquire_image(5e-6, 4, 32)
        assert img2.source_file.name == "nullspotPFM0001.ibw"
    assert values(fake.commands, rf'PV\("ScanSize", ({NUM})\)') == [5e-6, 5e-6]
    assert values(fake.commands, rf'PV\("ScanLines", ({NUM})\)') == [4, 4]

    class NoFrame(FakeIgor):
        def _frame(self):
            pass

    inst = driver(NoFrame(), image_timeout_s=5.0)
    inst.set_load(1000.0)
    with pytest.raises(InstrumentError, match=r'DoScanFunc\("DoScan_0"\).*nullspotPFM0000.ibw did not appear .* within 5 s'):
        inst.acquire_image(5e-6, 4, 32)


def test_full_run_through_the_fake_equals_the_virtual_run(tmp_path):
    loads, positions = [1000.0, 2500.0], np.arange(0.0, 36.0, 3.0)
    acquire(VirtualInstrument(VirtualConfig(seed=5)), loads, positions, tmp_path / "virtual")
    fake = FakeIgor(VirtualInstrument(VirtualConfig(seed=5)))
    with driver(fake) as inst:
        acquire(inst, loads, positions, tmp_path / "asylum")
    assert fake.violations == []
    assert_protective(fake.commands)
    a, v = analyze_load(tmp_path / "asylum").to_dict(), analyze_load(tmp_path / "virtual").to_dict()

    def same(x, y, where="result"):
        if isinstance(x, dict):
            assert set(x) == set(y), where
            for k in x:
                if k not in ("folder", "skipped"):
                    same(x[k], y[k], f"{where}.{k}")
        elif isinstance(x, (list, tuple)):
            assert len(x) == len(y), where
            for i, (p, q) in enumerate(zip(x, y)):
                same(p, q, f"{where}[{i}]")
        elif isinstance(x, float):
            # the inputs agree to the last bit but one: the load reaches the virtual instrument as
            # setpoint volts × k × InvOLS and the window as centre ± width/2; the fits then stop within
            # their own tolerances, so results agree to ~1e-9 relative (a 1e-6 check is still far
            # below any uncertainty: intervals are ≥ 1e-3 of the values)
            assert x == pytest.approx(y, rel=1e-6, abs=1e-12), where
            worst[0] = max(worst[0], abs(x - y) / max(abs(y), 1e-300))
        else:
            assert x == y, where

    worst = [0.0]
    same(a, v)
    print(f"largest relative difference asylum-through-fake vs virtual: {worst[0]:.2e}")
    assert a["loads_nN"] == loads and all(r["d_ns_ci_um"] is not None for r in a["loads"])
    folder = tmp_path / "asylum" / "L1000nN"
    log = read_log(next(folder.glob("*.csv")))
    assert list(log["position_x_um"]) == list(positions)
    assert log["setpoint_V"].iloc[0] == pytest.approx(1000e-9 / (fake.variables["SpringConstant"] * fake.variables["InvOLS"]))
    tune = read_tune(folder / "Tune_LaserSweep_X000_DCp0p000V_L1000nN_0000.txt")
    assert "SweepWidth" in tune.attrs["note"]  # Igor's own file (master variables in its note), copied in
    assert not (tmp_path / "asylum" / "truth.json").exists()


def test_settings_file_overrides_commands_and_limits(tmp_path):
    f = tmp_path / "lab.toml"
    f.write_text('max_load_nn = 1500\ntravel_um = [0, 40]\nbias_v = 0.5\n'
                 '[commands]\nbias = \'td_wv("Cypher.Output.A",{volts})\'\n')
    cfg, cmds = load_settings(f)
    assert cfg.max_load_nn == 1500 and cfg.travel_um == (0, 40) and cmds.bias.endswith(",{volts})")
    fake = FakeIgor()
    with AsylumInstrument(igor=fake, config=cfg, commands=cmds, settle_s=0.0, laser_settle_s=0.0):
        pass
    assert fake.commands[0] == 'td_wv("Cypher.Output.A",0.5)' and fake.bias_v == 0.0
    f.write_text("max_lod_nn = 1\n")
    with pytest.raises(ParameterError, match="unknown key.*max_lod_nn"):
        load_settings(f)
    with pytest.raises(ParameterError, match="unknown Asylum setting"):
        AsylumInstrument(igor=fake, max_lod_nn=1)
    assert IgorCommands().pv("ScanSize", 1e-5) == 'PV("ScanSize", 1e-05)'
    f.write_text("max_load_nn = 1500\n")
    opened = AsylumEntrypoint().open(str(f), progid="IgorPro.Application.9")  # nothing connects until used
    assert opened.config.progid == "IgorPro.Application.9" and opened.config.max_load_nn == 1500


def test_igor_paths():
    assert igor_path(r"C:\Data\run") == "C:Data:run:"
    assert igor_path("/tmp/a/b") == "tmp:a:b:"
    assert str(local_path(igor_path("/tmp/a/b"))) == "/tmp/a/b"


@pytest.mark.skipif(sys.platform == "win32", reason="the refusal is for machines without Igor Pro")
def test_cli_asylum_off_windows_is_one_line(tmp_path, capsys):
    assert main(["acquire", "--instrument", "asylum", "--out", str(tmp_path / "x")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs Windows with Igor Pro and pywin32" in err[0]
    assert not (tmp_path / "x").exists()
    with pytest.raises(InstrumentError, match="needs Windows"):
        AsylumInstrument().open()


def test_dry_run_module(tmp_path, capsys):
    from .fake_igor import main as dry_run

    assert dry_run([str(tmp_path / "dry")]) == 0
    out = capsys.readouterr().out
    assert "hardware violations: none; bias now 0 V" in out
    assert len(list((tmp_path / "dry" / "L1000nN").glob("Tune_*.txt"))) == 10
    assert json.loads((tmp_path / "dry" / "run.json").read_text())["loads_nN"] == [1000.0]


def test_run_positions_are_checked_against_the_travel_before_anything_moves(tmp_path):
    fake = FakeIgor()
    with pytest.raises(ParameterError, match=r"laser position 60 µm is outside the stage travel -50 … 50 µm"):
        acquire(driver(fake), [1000.0], [0.0, 10.0, 60.0], tmp_path / "run")
    assert fake.commands == [] and not (tmp_path / "run").exists()


def test_setpoint_follows_the_invols_along_the_lever(tmp_path):
    # optical lever: the InvOLS calibrated at each spot position changes (the real 1000 nN sweep goes
    # from 5.655e-7 to 4.645e-7 m/V over 29 µm and its setpoint from 1.241 to 1.511 V); the driver
    # re-reads it after every move so the load, V · k · InvOLS, stays the one asked for
    def invols(x_um):
        return REAL_INVOLS * (1 - 0.00617 * x_um)

    fake = FakeIgor(spring_constant=REAL_K, invols_along_lever=invols)
    loads_seen = []
    with driver(fake) as inst:
        inst.set_load(1000.0)
        for p in (0.0, 10.0, 29.0):
            inst.move_laser(p)
            loads_seen.append(fake.load_nn)
    assert loads_seen == pytest.approx([1000.0] * 3, rel=1e-12)
    volts = values(fake.commands, rf'PV\("DeflectionSetpointVolts", ({NUM})\)')
    assert volts[0] == pytest.approx(REAL_SETPOINT_V, rel=1e-3)
    assert volts[-1] == pytest.approx(1000e-9 / (REAL_K * invols(29.0)), rel=1e-12)
    assert volts[-1] == pytest.approx(1.511, rel=5e-3)  # the real log's last setpoint (1.5109 V)
