"""Stiffness sweeps: transitions, executors (serial, local pool, a real dask cluster), resume."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import nullspot as ns
from nullspot.cli import main
from nullspot.errors import NullspotError
from nullspot.store import ChunkStore, read_netcdf
from nullspot.studies import sweeps
from nullspot.studies.sweeps import SweepSpec, stiffness_sweep, sweep_json, transitions_of


@pytest.fixture(scope="module")
def spec_m3():
    return SweepSpec(ns.preset("multi75e-g"), ns.Contact(normal_stiffness=1.0, normal_damping=0.0), "m3",
                     k2_ratio=0.85)


def test_transitions_located_to_one_percent(spec_m3):
    ds = stiffness_sweep(spec_m3, np.geomspace(1e2, 1e9, 30), workers=1)
    tr = transitions_of(ds)
    d_ns = [t for t in tr if t["point"] == "d_ns"]
    assert [t["event"] for t in d_ns] == ["born", "expelled"]
    for t in tr:
        assert t["k1_high"] / t["k1_low"] <= 1.01
        # the refinement points are in the grid, on both sides of the transition
        k = ds.k1.values
        assert np.any(np.isclose(k, t["k1_low"])) and np.any(np.isclose(k, t["k1_high"]))
    # same numbers as the single-point API (continuation = lowest root at every k1)
    i = 7
    one = ns.operating_points(spec_m3.probe, ns.Contact(normal_stiffness=ds.k1.values[i], lateral_ratio=0.85,
                                                          normal_damping=0.0), "m3")
    assert ds.f_cr_hz.values[i] == pytest.approx(one.resonance.frequency, rel=1e-10)
    assert ds.attrs["first_mode_monotonic"] == 1
    assert bool(ds.refined.any())


def test_second_mode_no_crossing(spec_m3):
    # Suppl. Note 2: tracking the first two modes to 2.2 MHz found no crossing or veering
    from dataclasses import replace

    ds = stiffness_sweep(replace(spec_m3, second_mode=True, refine=False), np.geomspace(1e2, 1e9, 15), workers=1)
    assert ds.attrs["modes_cross_or_veer"] == 0 and ds.attrs["min_mode_ratio_f2_over_f1"] > 2
    assert np.all(ds.f2_undamped_hz.values < 2.2e6)


def test_pool_equals_serial(spec_m3):
    k = np.geomspace(1e2, 1e6, 60)
    a = stiffness_sweep(spec_m3, k, workers=1, chunk_size=10)
    b = stiffness_sweep(spec_m3, k, workers=2, chunk_size=10)
    np.testing.assert_array_equal(a.k1.values, b.k1.values)
    np.testing.assert_allclose(a.f_cr_hz.values, b.f_cr_hz.values, rtol=1e-12)
    np.testing.assert_array_equal(a.d_ns_kind.values, b.d_ns_kind.values)


def test_dask_cluster_equals_serial(spec_m3):
    distributed = pytest.importorskip("distributed")
    k = np.geomspace(1e3, 1e5, 12)
    serial = stiffness_sweep(spec_m3, k, workers=1, chunk_size=4)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        remote = stiffness_sweep(spec_m3, k, scheduler=cluster.scheduler_address, chunk_size=4)
    np.testing.assert_allclose(serial.f_cr_hz.values, remote.f_cr_hz.values, rtol=1e-12)
    np.testing.assert_allclose(serial.d_ns_from_end_um.values, remote.d_ns_from_end_um.values, rtol=1e-12)


def test_unreachable_scheduler(spec_m3):
    with pytest.raises(NullspotError, match="cannot reach the dask scheduler"):
        stiffness_sweep(spec_m3, [1e3, 1e4], scheduler="tcp://127.0.0.1:9")


def test_crash_then_resume_recomputes_nothing_finished(spec_m3, tmp_path, monkeypatch):
    k = np.geomspace(1e2, 1e6, 40)
    out = tmp_path / "s.nc"
    params = {"k": k.tolist()}
    calls = []
    real = sweeps._task

    def crashing(args):
        if len(calls) == 3:
            raise RuntimeError("instrument unplugged")
        calls.append(args[1][0])
        return real(args)

    monkeypatch.setattr(sweeps, "_task", crashing)
    with pytest.raises(RuntimeError):
        stiffness_sweep(spec_m3, k, workers=1, chunk_size=5, store=ChunkStore(out, params, resume=False))
    assert not out.exists()  # nothing that looks complete
    store = ChunkStore(out, params, resume=True)
    assert store.done() == {0, 1, 2}
    calls.clear()
    monkeypatch.setattr(sweeps, "_task", lambda a: (calls.append(a[1][0]), real(a))[1])
    ds = stiffness_sweep(spec_m3, k, workers=1, chunk_size=5, store=store)
    store.finish(ds)
    assert len(calls) == 5  # 8 chunks, 3 already finished
    full = stiffness_sweep(spec_m3, k, workers=1, chunk_size=5)
    np.testing.assert_allclose(read_netcdf(out).f_cr_hz.values, full.f_cr_hz.values, rtol=1e-12)
    with pytest.raises(NullspotError, match="different parameters"):
        ChunkStore(tmp_path / "t.nc", params, resume=False)  # fine: new
        other = ChunkStore(tmp_path / "t.nc", {"k": [1.0]}, resume=True)  # noqa: F841


def test_kill_and_resume_cli(tmp_path):
    out = tmp_path / "sweep.nc"
    args = [sys.executable, "-m", "nullspot.cli", "sweep", "--model", "m3", "--k1-range", "1e2:1e7:600",
            "--out", str(out), "--quiet", "--workers", "1", "--no-refine"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    partial = tmp_path / "sweep.nc.partial"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(partial.glob("chunk_*.json"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = len(list(partial.glob("chunk_*.json")))
    assert 3 <= finished < 24 and not out.exists()
    r = subprocess.run(args + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.exists() and not partial.exists()
    ds = read_netcdf(out)
    assert ds.sizes["k1"] == 600 and np.all(np.isfinite(ds.f_cr_hz.values))


def test_cli_json_contract(capsys):
    code = main(["sweep", "--model", "m3", "--k2-ratio", "0.85", "--k1-range", "1e2:1e9:12", "--json", "--workers", "1"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(d) >= {"k1", "f_cr_hz", "d_ns", "s_ns", "d_esbs", "s_esbs", "transitions"}
    n = len(d["k1"])
    for p in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
        assert set(d[p]) == {"from_end_um", "x_over_l", "depth", "kind"}
        assert all(len(v) == n for v in d[p].values())
    assert n > 12  # refinement points are included in the output grid
    assert {"point", "event", "k1"} <= set(d["transitions"][0])
    assert {t["event"] for t in d["transitions"]} <= {"born", "expelled", "kind-change"}


@pytest.mark.parametrize("args,words", [
    (["--k1-range", "1e6:1e2:5"], "inverted"), (["--k1-range", "0:1e2:5"], "positive"),
    (["--k1-range", "1e2:1e3:1"], "N ≥ 2"), (["--k1-range", "abc"], "MIN:MAX:N"),
    (["--resume"], "--out"), (["--scheduler", "tcp://127.0.0.1:9", "--k1-range", "1e2:1e3:2"], "scheduler"),
])
def test_cli_bad_input(capsys, args, words):
    code = main(["sweep", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1 and words in err[0]


def test_cli_profiles_in_output(tmp_path, capsys):
    out = tmp_path / "p.nc"
    assert main(["sweep", "--k1-range", "1e2:1e6:6", "--profiles", "1e3,1e5", "--out", str(out), "--quiet",
                 "--workers", "1", "--no-refine"]) == 0
    ds = read_netcdf(out)
    assert ds.profile_on_resonance.dims == ("k_star", "profile_x")
    # normalised profiles: max 1, and the resonant one dips to ~0 at the D-NS
    assert np.allclose(ds.profile_on_resonance.max("profile_x"), 1.0)
    assert float(ds.profile_on_resonance.sel(k_star=1e5).min()) < 1e-2
    assert main(["sweep", "--profiles", "-3"]) != 0
