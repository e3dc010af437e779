"""The automated workflow on the virtual instrument: files, truth, end-to-end recovery, faults."""

import json

import numpy as np
import pytest

from nullspot.cli import main
from nullspot.errors import NullspotError, ParameterError
from nullspot.experiment import analyze_load, read_log
from nullspot.instrument import Instrument, InstrumentError, VirtualConfig, VirtualInstrument, acquire

LOADS = [1000.0, 4000.0, 8000.0]  # k* ≈ 2.2, 3.4, 4.3 kN/m: interior blind spots in the beam model
POSITIONS = np.arange(0.0, 36.0, 2.0)


def test_virtual_instrument_is_an_instrument():
    assert isinstance(VirtualInstrument(), Instrument)


def test_hertz_stiffness():
    vi = VirtualInstrument(VirtualConfig(tip_radius_m=100e-9, reduced_modulus_pa=100e9))
    # k* = (6 E*² R F)^(1/3): doubling F multiplies k* by 2^(1/3)
    assert vi.stiffness(1000.0) == pytest.approx((6 * 1e22 * 1e-7 * 1e-6) ** (1 / 3), rel=1e-12)
    assert vi.stiffness(2000.0) / vi.stiffness(1000.0) == pytest.approx(2 ** (1 / 3), rel=1e-12)
    table = VirtualInstrument(VirtualConfig(stiffness_table=((100.0, 1e3), (1e4, 1e5))))
    assert table.stiffness(1000.0) == pytest.approx(1e4, rel=1e-9)  # log–log interpolation


@pytest.mark.parametrize("detection", ["displacement", "slope"])
def test_end_to_end_recovers_truth(tmp_path, detection):
    vi = VirtualInstrument(VirtualConfig(detection=detection, seed=3))
    acquire(vi, LOADS, POSITIONS, tmp_path / "run")
    truth = json.loads((tmp_path / "run" / "truth.json").read_text())
    res = analyze_load(tmp_path / "run").to_dict()
    assert res["loads_nN"] == LOADS
    checked = 0
    for row, t in zip(res["loads"], truth["per_load"]):
        lo, hi = row["d_ns_ci_um"]
        assert lo <= t["ns_um"] <= hi and hi - lo < 1.0, (row, t)
        for k in ("trace", "retrace", "average"):
            true = t["esbs_um"][k]
            if true is None or not (POSITIONS[0] <= true <= POSITIONS[-1]):
                continue
            lo, hi = row["d_esbs_um"][f"{k}_ci_um"]
            assert lo <= true <= hi and hi - lo < 6.0, (k, row["d_esbs_um"], t)
            checked += 1
        # contact resonance rises with load (Fig. S4)
    assert np.all(np.diff([r["f_cr_hz"] for r in res["loads"]]) > 0)
    assert checked >= 6  # the blind spots of at least three loads were scored


def test_fault_mid_run_keeps_a_consistent_resumable_folder(tmp_path):
    run = tmp_path / "run"
    with pytest.raises(InstrumentError, match="step 7"):
        acquire(VirtualInstrument(VirtualConfig(fail_at_step=7)), LOADS[:2], POSITIONS[:6], run)
    folder = run / "L1000nN"
    log = read_log(next(folder.glob("*.csv")))
    tunes = sorted(folder.glob("Tune_*.txt"))
    images = sorted(folder.glob("*.ibw"))
    # step 1 locates the resonance, then each position is a tune + an image: 2 finished positions
    assert len(log) == len(tunes) == len(images) == 2
    assert not list(run.rglob(".*.tmp"))
    with pytest.raises(NullspotError, match="resume"):
        acquire(VirtualInstrument(), LOADS[:2], POSITIONS[:6], run)
    summary = acquire(VirtualInstrument(), LOADS[:2], POSITIONS[:6], run, resume=True)
    assert summary["acquired"] == 12
    assert len(read_log(next(folder.glob("*.csv")))) == 6 and len(list(folder.glob("Tune_*.txt"))) == 6
    with pytest.raises(NullspotError, match="other loads"):
        acquire(VirtualInstrument(), LOADS, POSITIONS[:6], run, resume=True)


def test_bad_inputs(tmp_path):
    vi = VirtualInstrument()
    with pytest.raises(ParameterError, match="off the lever"):
        acquire(vi, LOADS, [0.0, 500.0], tmp_path / "a")
    assert not (tmp_path / "a").exists()
    with pytest.raises(ParameterError, match="positive"):
        acquire(vi, [0.0], POSITIONS, tmp_path / "b")
    with pytest.raises(InstrumentError, match="misses the contact resonance"):
        acquire(vi, LOADS, POSITIONS[:2], tmp_path / "c", locate_window_hz=(1e3, 5e4))
    with pytest.raises(ParameterError, match="detection"):
        VirtualConfig(detection="capacitive")


def test_cli_acquire_and_analyze_load_contract(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["acquire", "--instrument", "virtual", "--loads", "1000,4000,8000", "--positions", "0:36:3",
                 "--out", str(out), "--seed", "1", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["acquired"] == 36
    assert main(["analyze-load", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["loads_nN"] == LOADS
    for row in d["loads"]:
        assert {"d_ns_um", "d_ns_ci_um", "d_esbs_um", "f_cr_hz"} <= set(row)
        assert {"trace", "retrace", "average", "trace_ci_um", "retrace_ci_um", "average_ci_um"} <= set(row["d_esbs_um"])
    assert main(["acquire", "--instrument", "nonesuch", "--out", str(tmp_path / "x")]) != 0
    assert "unknown instrument 'nonesuch': registered are asylum, replay, virtual" in capsys.readouterr().err


def test_stiffness_drift_moves_the_resonance_during_a_run(tmp_path):
    # +50 %/h drift of k*: positions acquired later see a stiffer contact, hence a higher f_CR
    acquire(VirtualInstrument(VirtualConfig(stiffness_drift_per_hour=0.5, seconds_per_image_line=30.0)),
            [4000.0], np.arange(0.0, 30.0, 5.0), tmp_path / "run")
    from nullspot.experiment import analyze_sweep
    from nullspot.experiment.io import find_log

    folder = tmp_path / "run" / "L4000nN"
    fr = analyze_sweep([str(folder)], log=find_log(folder)).branches["resonance_hz"].values
    ok = np.isfinite(fr)
    assert ok.sum() >= 4 and np.all(np.diff(fr[ok]) > 0)


# --------------------------------------------------------------------------------------------
# the adaptive acquisition writes and resumes a run folder like a dense run (issue #10)
# --------------------------------------------------------------------------------------------

ADAPTIVE_LOADS = [1000.0, 1750.0]
ADAPTIVE_SPAN = np.arange(5.0, 35.0, 1.0)  # the virtual default span at these loads
# a tolerance no interval reaches: every search takes its whole budget, 7 tunes per load
ADAPTIVE_ARGS = {"tol_um": 1e-6, "max_points": 7}


def _files(run):
    from nullspot.atomic import LOCK_NAME

    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*"))
            if p.is_file() and p.name != LOCK_NAME}


@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory):
    from nullspot.instrument.adaptive import acquire_adaptive

    run = tmp_path_factory.mktemp("adaptive") / "run"
    summary = acquire_adaptive(VirtualInstrument(VirtualConfig(seed=5)), ADAPTIVE_LOADS, ADAPTIVE_SPAN, run,
                               **ADAPTIVE_ARGS)
    return run, summary


def test_adaptive_run_folder_is_a_dense_run_folder(adaptive_run, tmp_path, capsys):
    run, summary = adaptive_run
    dense = tmp_path / "dense"
    acquire(VirtualInstrument(VirtualConfig(seed=5)), ADAPTIVE_LOADS, ADAPTIVE_SPAN[:2], dense,
            image_lines=2, image_points=8)
    for name in ("run.json", "truth.json"):  # the same keys
        a, d = (json.loads((r / name).read_text()) for r in (run, dense))
        assert set(a) == set(d), name
    a, d = (json.loads((r / "truth.json").read_text()) for r in (run, dense))
    assert [set(t) for t in a["per_load"]] == [set(t) for t in d["per_load"]] and a["loads_nN"] == ADAPTIVE_LOADS
    for load, r in zip(ADAPTIVE_LOADS, summary["adaptive"]):
        sub = f"L{int(load)}nN"
        (log_a,), (log_d,) = (list((x / sub).glob("*.csv")) for x in (run, dense))
        assert log_a.name == log_d.name  # the same log, the same columns
        assert log_a.read_text().splitlines()[0] == log_d.read_text().splitlines()[0]
        log = read_log(log_a)
        # the log lists the positions measured, in the order measured, row i ↔ tune file i
        assert list(log["position_x_um"]) == r["positions_um"] and len(r["positions_um"]) == 7
        tunes = sorted((run / sub).glob("Tune_LaserSweep_X*_DCp0p000V_L*nN_*.txt"), key=lambda t: t.stem[-4:])
        assert [int(t.stem[-4:]) for t in tunes] == list(range(7))
        assert [t.name.split("_X")[1].split("_")[0] for t in tunes] == [f"{round(p * 1000)}" for p in r["positions_um"]]
        assert not list((run / sub).glob("*.ibw")) and (run / sub / "window.json").exists()
    # every downstream command reads it like a dense run
    assert main(["analyze-sweep", str(run / "L1000nN"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["d_ns_um"] == pytest.approx(summary["adaptive"][0]["d_ns_um"], abs=1e-9)  # the same analysis
    assert main(["analyze-load", str(run), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["loads_nN"] == ADAPTIVE_LOADS and all(row["d_ns_um"] is not None for row in d["loads"])
    assert main(["fit-sweep", str(run / "L1000nN"), "--json"]) in (0, 1)
    d = json.loads(capsys.readouterr().out)
    assert d["d_ns_um"] is not None and {"ok", "reasons", "f_cr_hz"} <= set(d)
    assert main(["report", str(run), "--out", str(tmp_path / "report.html"), "--no-fit", "--quiet"]) == 0
    assert (tmp_path / "report.html").stat().st_size > 0


def test_interrupted_adaptive_run_resumes_to_the_uninterrupted_files(adaptive_run, tmp_path):
    from nullspot.instrument.adaptive import acquire_adaptive

    full, summary = adaptive_run
    run = tmp_path / "run"
    # step 1 locates the resonance of 1000 nN, steps 2–8 its 7 tunes, 9 that of 1750 nN: fail at its 3rd tune
    with pytest.raises(InstrumentError, match="step 12"):
        acquire_adaptive(VirtualInstrument(VirtualConfig(seed=5, fail_at_step=12)), ADAPTIVE_LOADS, ADAPTIVE_SPAN,
                         run, **ADAPTIVE_ARGS)
    assert len(read_log(next((run / "L1750nN").glob("*.csv")))) == 2 and not (run / "L1750nN" / "x").exists()
    with pytest.raises(NullspotError, match="resume"):
        acquire_adaptive(VirtualInstrument(VirtualConfig(seed=5)), ADAPTIVE_LOADS, ADAPTIVE_SPAN, run, **ADAPTIVE_ARGS)
    with pytest.raises(NullspotError, match="other loads"):
        acquire_adaptive(VirtualInstrument(VirtualConfig(seed=5)), ADAPTIVE_LOADS, ADAPTIVE_SPAN, run, tol_um=1e-5,
                         max_points=7, resume=True)
    with pytest.raises(NullspotError, match="other loads"):  # a dense resume of an adaptive folder
        acquire(VirtualInstrument(VirtualConfig(seed=5)), ADAPTIVE_LOADS, ADAPTIVE_SPAN, run, resume=True)
    vi = VirtualInstrument(VirtualConfig(seed=5))
    resumed = acquire_adaptive(vi, ADAPTIVE_LOADS, ADAPTIVE_SPAN, run, resume=True, **ADAPTIVE_ARGS)
    assert vi.steps == 5  # only the 5 tunes not yet on file were acquired
    assert resumed["adaptive"] == summary["adaptive"] and resumed["acquired"] == summary["acquired"] == 14
    assert _files(run) == _files(full)
