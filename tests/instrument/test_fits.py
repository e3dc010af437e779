"""Calibration from resonances, spectrogram fits and the Monte Carlo error budget."""

import json
import math

from dataclasses import replace

import numpy as np
import pytest

import nullspot as ns
from nullspot.cli import main
from nullspot.experiment.io import find_log
from nullspot.instrument import VirtualConfig, VirtualInstrument, acquire
from nullspot.instrument.calibrate import CalibrationError, calibrate_contact, calibrate_free
from nullspot.resonance import complex_eigenfrequency
from nullspot.studies.budget import error_budget, summarize


@pytest.fixture(scope="module")
def true_probe():
    return ns.preset("multi75e-g").replace(mass=5.5e-11, free_resonance=None, tip_mass=2e-12, air_damping=150.0)


def free_measurement(probe):
    bm = ns.BeamModel(probe, ns.Contact(normal_stiffness=0.0, normal_damping=0.0), "m3")
    w = complex_eigenfrequency(bm, ns.eigenfrequencies(bm, 2)[0])
    return w.real, np.abs(w) / (2 * w.imag)  # damped frequencies and Q of modes 1, 2


def test_free_calibration_recovers_masses_and_damping(true_probe):
    f, q = free_measurement(true_probe)
    # the damped peak sits g²/8ω² below the undamped one: immaterial at Q ~ 1e3 (1e-7)
    r = calibrate_free(ns.preset("multi75e-g"), f[0], f[1], q[0], q[1])
    assert r["mass_kg"] == pytest.approx(5.5e-11, rel=1e-6)
    assert r["tip_mass_kg"] == pytest.approx(2e-12, rel=1e-4)
    assert r["air_damping_per_s"] == pytest.approx(150.0, rel=1e-6)
    # mass-proportional damping: Q_n = ω_n/g for every mode
    assert r["q2_predicted"] == pytest.approx(q[1], rel=1e-6)
    with pytest.raises(CalibrationError, match="tip mass can only raise"):
        calibrate_free(ns.preset("multi75e-g"), 75e3, 400e3)


def test_contact_calibration(true_probe):
    c = ns.Contact.isotropic(3e3, tip_model="cone-full", normal_damping=2e-4)
    res = ns.contact_resonance(true_probe, c, "m4")
    r = calibrate_contact(true_probe, res.frequency, res.q_factor, 1.0)
    assert r["k1_n_per_m"] == pytest.approx(3e3, rel=1e-4)
    assert r["c1_n_s_per_m"] == pytest.approx(2e-4, rel=1e-4)
    with pytest.raises(CalibrationError, match="outside"):
        calibrate_contact(true_probe, 5e6)


def test_budget_degenerate_and_thresholds():
    p = ns.preset("multi75e-g")
    ds = error_budget(p, {}, (1e4, 1e4), samples=3, threshold_pm_per_v=0.0, threshold_pct=1e9, workers=1)
    ops = ns.operating_points(p, ns.Contact.isotropic(1e4, tip_model="cone-full"), "m4")
    np.testing.assert_allclose(ds.d_ns_from_end_um.values, ops.d_ns.from_end_um, rtol=1e-9)
    np.testing.assert_allclose(ds.separation_um.values, ops.d_ns.from_end_um - ops.d_esbs.from_end_um, rtol=1e-9)
    # parked at its own blind spot, the error is the spot-averaging residual: far below the
    # error a 1 µm misplacement makes
    assert np.all(ds.parked_error_pm_per_v.values < 0.2 * np.abs(ds.gradient_pm_per_v_per_um.values))
    assert ds.attrs["p_error_above_threshold_pm"] == 1.0 and ds.attrs["p_error_above_threshold_pct"] == 0.0


def test_budget_pool_equals_serial_and_spreads():
    p = ns.preset("multi75e-g")
    tol = {"tilt": math.radians(1.0), "tip_height": 1e-6}
    a = error_budget(p, tol, (3e3, 3e4), samples=6, seed=4, workers=1)
    b = error_budget(p, tol, (3e3, 3e4), samples=6, seed=4, workers=2)
    np.testing.assert_allclose(a.d_esbs_from_end_um.values, b.d_esbs_from_end_um.values, rtol=1e-12)
    s = summarize(a)
    assert s["d_esbs_from_end_um"]["std"] > 0 and s["failed_samples"] == 0


def test_cli(capsys, tmp_path, true_probe):
    f, q = free_measurement(true_probe)
    out = tmp_path / "cal.toml"
    assert main(["calibrate", "--f1-khz", str(f[0] / 1e3), "--f2-khz", str(f[1] / 1e3), "--q1", str(q[0]),
                 "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["tip_mass_ng"] == pytest.approx(2.0, rel=1e-3)
    assert ns.load_probe(out).tip_mass == pytest.approx(2e-12, rel=1e-3)
    assert main(["budget", "--tolerance", "tilt_deg=1", "--samples", "4", "--kstar-range", "3e3:3e4", "--json",
                 "--workers", "1", "--threshold-pct", "0.01"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["samples"] == 4 and "p_error_above_threshold_pct" in s
    assert main(["budget", "--tolerance", "tilt=1"]) != 0
    assert "toleranced" in capsys.readouterr().err


def test_adaptive_needs_fewer_positions_than_a_dense_sweep(tmp_path):
    """At the default noise the adaptive search reaches an interval within 1.5× the dense sweep's
    with fewer than half its tunes (measured: 12 of 35, 3.3 against 2.4 nm; the dense sweep's local
    window is chosen by its goodness of fit, so its interval is set by the noise of the ~10
    positions nearest the null, which the search also measures); where the noise is 40× the
    default, d_ns's local fit of the positions nearest the null cannot beat it, and the search stops
    once more positions stop narrowing the interval (issue #10)."""
    from nullspot.experiment import analyze_sweep
    from nullspot.instrument.adaptive import adaptive_d_ns

    cfg = VirtualConfig(seed=2)
    dense_pos = np.arange(0.0, 35.0, 1.0)
    acquire(VirtualInstrument(cfg), [4000.0], dense_pos, tmp_path / "dense")
    dense = analyze_sweep([str(tmp_path / "dense" / "L4000nN")], log=find_log(tmp_path / "dense" / "L4000nN")).dns
    width = dense.ci_um[1] - dense.ci_um[0]
    vi = VirtualInstrument(cfg)
    r = adaptive_d_ns(vi, 4000.0, (0.0, 34.0), tol_um=1.5 * width, max_points=35)
    truth = vi.truth(4000.0, (0.0, 34.0))["ns_um"]
    assert r["converged"] and r["n_positions"] < dense_pos.size / 2
    lo, hi = r["d_ns_ci_um"]
    assert lo <= truth <= hi
    noisy = VirtualInstrument(replace(cfg, noise_pm_per_rthz=0.2))
    r = adaptive_d_ns(noisy, 4000.0, (0.0, 34.0), tol_um=1e-4, max_points=35)
    assert not r["converged"] and r["n_positions"] < 20
    lo, hi = r["d_ns_ci_um"]
    assert lo <= truth <= hi


@pytest.mark.parametrize("model", ["m1", "m2", "m3", "m4"])
def test_state_basis_reproduces_the_fields(model):
    """fields = Σ_s state_s · basis_s (the fields are linear in the solution state, the basis does not
    see the contact): against BeamModel.fields, for a batch of contacts, piezo, body-electrostatic
    and base-motion drives, on few (closed-form) and many (series) positions, z and z′."""
    from nullspot.drive import Drive
    from nullspot.solver import BeamModel

    p = ns.preset("multi75e-g")
    c = ns.Contact.isotropic(3e3, tip_model="cone-full", normal_damping=4e-5)
    amps = np.array([Drive(sample_normal=1e-12).amplitudes(), Drive.body_electrostatic(1.0, 1.0).amplitudes(),
                     Drive(base_displacement=1e-12).amplitudes()])
    k = np.array([1e3, 2e3, 5e3])
    om = 2 * np.pi * np.linspace(200e3, 500e3, 11)
    bm = BeamModel(p, c, model, normal_stiffness=k, lateral_stiffness=k)
    for nx in (7, 40):
        x = np.sort(np.random.default_rng(nx).uniform(0, 1, nx))
        ref = bm.fields(np.broadcast_to(om, (3, 11)), x, amps, orders=(0, 1))
        state = bm.solution(np.broadcast_to(om, (3, 11)), amps).state()
        basis = BeamModel(p, c, model).state_basis(om, x, orders=(0, 1))
        for j in (0, 1):
            got = np.einsum("kfds,fsx->kfdx", state, basis[j])
            assert np.max(np.abs(got - ref[j])) < 1e-12 * np.max(np.abs(ref[j]))


@pytest.mark.parametrize("detection", ["displacement", "slope"])
def test_detect_per_centre_stiffness_matches_one_solve_per_centre(detection):
    """detect with one k* per spot centre (one batched solve on the spot basis) against one plain
    detect call per centre and contact."""
    from nullspot.drive import Drive
    from nullspot.instrument.detection import detect

    p = ns.preset("multi75e-g")
    c = ns.Contact(normal_stiffness=2e3, lateral_ratio=1.0, tip_model="cone-full", normal_damping=4e-5)
    drives = {"p": Drive(sample_normal=1e-12), "e": Drive.body_electrostatic(1.0, 1.0)}
    xc = p.length - 36e-6 + np.arange(0, 36, 3.0) * 1e-6  # the last spots reach past the free end
    k = np.linspace(1.3e3, 1.5e3, xc.size)
    f = np.linspace(340e3, 370e3, 40)
    got = detect(p, c, "m4", detection, 4.0, f, xc, drives, normal_stiffness=k)
    for i, ki in enumerate(k):
        one = detect(p, c.replace(normal_stiffness=ki, lateral_stiffness=ki, lateral_ratio=None), "m4", detection,
                     4.0, f, xc[i:i + 1], drives)
        for name in drives:
            assert np.max(np.abs(got[name][:, i] - one[name][:, 0])) < 1e-12 * np.max(np.abs(one[name]))
