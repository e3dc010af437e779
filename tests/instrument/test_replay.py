"""Replay of recorded sweeps: the shared real sample and a 30-position recording of the virtual
instrument; the adaptive D-NS search on recorded data needs fewer tunes than the dense sweep."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from nullspot.cli import main
from nullspot.errors import ParameterError
from nullspot.experiment import analyze_load, analyze_sweep, read_tune
from nullspot.instrument import Instrument, InstrumentError, VirtualConfig, VirtualInstrument, acquire
from nullspot.instrument.replay import ReplayInstrument, recorded_spacing

SAMPLE = Path(__file__).resolve().parents[3] / "shared" / "data" / "laser_sweep_1000nN"
if not SAMPLE.is_dir():
    SAMPLE = Path("/work/shared/data/laser_sweep_1000nN")
needs_sample = pytest.mark.skipif(not SAMPLE.is_dir(), reason="shared real sweep sample not present")
DENSE = np.arange(0.0, 30.0, 1.0)  # 30 positions, 1 µm apart, like the real sweep


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A full 30-position sweep at 1000 nN recorded with the virtual instrument (tunes, images, log)."""
    run = tmp_path_factory.mktemp("recorded") / "run"
    acquire(VirtualInstrument(VirtualConfig(seed=11)), [1000.0], DENSE, run, image_lines=4, image_points=32)
    return run


def test_recorded_spacing():
    assert recorded_spacing(np.arange(0.0, 30.0, 1.0), 0.01) == pytest.approx(1.0)
    assert recorded_spacing(np.array([0.0, 10.0, 25.0]), 0.01) == pytest.approx(5.0)
    assert recorded_spacing(np.array([2.0, 2.25, 3.5, 4.0]), 0.01) == pytest.approx(0.25)
    assert recorded_spacing(np.array([0.0, 0.1, 0.2]) + 1e-4, 0.01) == pytest.approx(0.1)


@needs_sample
def test_replay_of_the_shared_real_sample():
    r = ReplayInstrument(SAMPLE)
    assert isinstance(r, Instrument)
    assert r.loads_nn == [1000.0] and list(r.positions_um) == [0.0, 10.0, 25.0]
    assert r.stage_resolution_um == pytest.approx(5.0)
    with pytest.raises(ParameterError, match=r"3 µm was not recorded .*recorded: 0, 10, 25 µm"):
        r.move_laser(3.0)
    with pytest.raises(ParameterError, match=r"no sweep recorded at 250 nN.*recorded: 1000 nN"):
        r.set_load(250.0)
    r.set_load(1000.0)
    r.move_laser(10.004)  # within the 0.01 µm tolerance
    t = r.acquire_tune(150e3, 800e3, 400)
    f = SAMPLE / "Tune_LaserSweep_X10000_DCp0p000V_L1000nN_0010.txt"
    ds = read_tune(f)
    assert t.source_file == f
    np.testing.assert_array_equal(t.amplitude_v, ds["amplitude"].values)
    np.testing.assert_array_equal(t.frequency_hz, ds["frequency"].values)
    assert t.metadata["InvOLS"] == ds.attrs["note"]["InvOLS"] and t.metadata["LaserPositionUm"] == 10.0
    with pytest.raises(InstrumentError, match="outside the requested"):
        r.acquire_tune(600e3, 800e3, 100)
    with pytest.raises(InstrumentError, match="no PFM image was recorded at 10 µm"):
        r.acquire_image(10e-6, 16, 128)


def test_replayed_run_holds_the_recorded_files_and_analyses_the_same(recorded, tmp_path):
    r = ReplayInstrument(recorded)
    assert r.stage_resolution_um == pytest.approx(1.0)
    acquire(r, [1000.0], DENSE, tmp_path / "replayed", image_lines=4, image_points=32)
    src, dst = recorded / "L1000nN", tmp_path / "replayed" / "L1000nN"
    for f in sorted(src.glob("Tune_*.txt")) + sorted(src.glob("PFM_*.ibw")):
        assert (dst / f.name).read_bytes() == f.read_bytes(), f.name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a, b = analyze_load(recorded).to_dict(), analyze_load(tmp_path / "replayed").to_dict()
    assert a["loads"][0]["d_ns_um"] == b["loads"][0]["d_ns_um"]
    assert a["loads"][0]["d_esbs_um"] == b["loads"][0]["d_esbs_um"]
    with pytest.raises(ParameterError, match="30.5 µm was not recorded"):
        acquire(ReplayInstrument(recorded), [1000.0], [0.0, 30.5], tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def _dense(folder: Path) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return analyze_sweep([str(folder)]).to_dict()


def test_adaptive_on_a_full_recorded_sweep_needs_fewer_tunes(recorded, tmp_path, capsys):
    dense = _dense(recorded / "L1000nN")
    lo, hi = dense["d_ns_ci_um"]
    width = hi - lo
    assert main(["acquire", "--instrument", f"replay:{recorded}", "--adaptive-tol-um", f"{width:.6f}",
                 "--out", str(tmp_path / "adaptive"), "--json"]) == 0
    (run,) = json.loads(capsys.readouterr().out)["adaptive"]
    assert set(run["positions_um"]) <= set(DENSE)  # only recorded positions were asked for
    assert run["n_positions"] < len(DENSE)  # fewer tunes than the dense sweep ...
    a_lo, a_hi = run["d_ns_ci_um"]
    assert a_hi - a_lo <= width * (1 + 1e-9)  # ... for an interval as narrow as the dense sweep's
    assert a_lo <= dense["d_ns_um"] <= a_hi or lo <= run["d_ns_um"] <= hi  # and consistent with it
    # each adaptive tune file is the recorded file itself (the instrument's own file is kept)
    recorded_bytes = {q.read_bytes() for q in (recorded / "L1000nN").glob("Tune*.txt")}
    written = sorted((tmp_path / "adaptive").rglob("Tune_LaserSweep_*.txt"))
    assert len(written) == run["n_positions"] and all(q.read_bytes() in recorded_bytes for q in written)
    print(f"recorded 30-position sweep: adaptive {run['n_positions']} tunes, D-NS {run['d_ns_um']:.3f} "
          f"[{a_lo:.3f}, {a_hi:.3f}] µm; dense 30 tunes, {dense['d_ns_um']:.3f} [{lo:.3f}, {hi:.3f}] µm")


@needs_sample
def test_adaptive_runs_on_the_shared_sample(tmp_path, capsys):
    assert main(["acquire", "--instrument", f"replay:{SAMPLE}", "--adaptive-tol-um", "0.2",
                 "--out", str(tmp_path / "adaptive"), "--json"]) == 0
    (run,) = json.loads(capsys.readouterr().out)["adaptive"]
    assert set(run["positions_um"]) <= {0.0, 10.0, 25.0} and run["n_positions"] == 3
    dense = _dense(SAMPLE)
    assert run["d_ns_um"] == pytest.approx(dense["d_ns_um"], abs=1e-9)  # the same three tunes
    print(f"shared sample: adaptive {run['n_positions']} tunes, D-NS {run['d_ns_um']:.3f} µm, CI "
          f"{run['d_ns_ci_um']}; dense analysis {dense['d_ns_um']:.3f} µm, CI {dense['d_ns_ci_um']}")


def test_cli_replay_errors(tmp_path, capsys):
    assert main(["acquire", "--instrument", "replay", "--out", str(tmp_path / "x")]) != 0
    assert "replay needs the recorded folder" in capsys.readouterr().err
    assert main(["acquire", "--instrument", f"replay:{tmp_path / 'nothing'}", "--out", str(tmp_path / "x")]) != 0
    assert "not a folder" in capsys.readouterr().err


def test_replay_reads_each_recorded_file_once(recorded, file_reads):
    """Opening a replay parses each tune and the sweep log once; serving a tune (even twice) reads
    nothing again, and hands out copies (a caller that changes them does not change the replay)."""
    import nullspot.experiment.io as io
    from nullspot.experiment.io import files

    file_reads(files, "read_tune", "read_log")
    reads = file_reads(io, "read_tune", "read_log")
    r = ReplayInstrument(recorded)
    r.set_load(1000.0)
    for x in (*DENSE, *DENSE):
        r.move_laser(float(x))
        t = r.acquire_tune(0.0, 1e9, 100)
        t.amplitude_v[:] = -1.0
    tunes = sorted((recorded / "L1000nN").glob("Tune_*.txt"))
    assert len(tunes) == len(DENSE)
    assert {q.name: reads[q.name] for q in tunes} == {q.name: 1 for q in tunes}
    logs = [n for n in reads if n.endswith(".csv")]
    assert logs and all(reads[n] == 1 for n in logs), dict(reads)
    r.move_laser(0.0)
    np.testing.assert_array_equal(r.acquire_tune(0.0, 1e9, 100).amplitude_v,
                                  read_tune(tunes[0])["amplitude"].values)
