"""fit-sweep (issue #10): recovers the virtual instrument's own truth within its intervals, fails
loudly on data it cannot describe, refuses bad input with one error line; the realistic virtual
preset and its resume-safe noise; calibrate --f2-khz with uncertainties."""

from __future__ import annotations

import importlib.util
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import nullspot as ns
from nullspot.cli import main
from nullspot.instrument.calibrate import calibrate_free
from nullspot.instrument.fit import FitError, fit_sweep
from nullspot.instrument.virtual import REALISTIC, VirtualConfig, VirtualInstrument, realistic_config
from nullspot.instrument.workflow import acquire

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "laser_sweep_1000nN"
BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "coverage_fit.py"
CONTRACT = ("ok", "k_star_n_per_m", "c1_n_s_per_m", "f_free_hz", "origin_from_end_um", "drive_ratio", "f_cr_hz", "q",
            "chi2_reduced", "d_ns_um", "d_ns_ci_um", "s_ns_um", "s_ns_ci_um", "d_esbs_um", "d_esbs_ci_um", "s_esbs_um",
            "s_esbs_ci_um", "reasons")


def _coverage_module():
    spec = importlib.util.spec_from_file_location("coverage_fit", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def cov():
    return _coverage_module()


@pytest.fixture(scope="module")
def virtual_fit(cov):
    spec, vi = cov.simulated_spectrogram(11)
    return spec, vi, fit_sweep(spec, ns.preset("multi75e-g")), cov.truth_points(vi, 1000.0)


def test_fit_recovers_the_virtual_truth_within_its_intervals(virtual_fit):
    spec, vi, fit, truth = virtual_fit
    d = fit.to_dict()
    assert d["ok"], d["reasons"]
    assert set(CONTRACT) <= set(d)
    # same model as the data: residual at the noise (χ²ᵣ = 1 ± √(2/dof) ≈ ±0.03; 6σ)
    assert abs(d["chi2_reduced"] - 1) < 6 * math.sqrt(2 / d["dof"])
    # the model resonance within one line width of every measured peak
    for f_m, q_m in zip(d["measured_resonance_hz"], d["measured_q"]):
        assert abs(d["f_cr_hz"] - f_m) < f_m / q_m
    # the free resonance and stage origin (free parameters) come back within 4 standard errors
    assert abs(math.log(d["f_free_hz"] / REALISTIC["probe_free_resonance_hz"])) < 4 * d["stderr"]["ln_f_free"]
    assert abs(d["origin_from_end_um"] - vi.config.origin_from_end_um) < 4 * d["stderr"]["origin_um"]
    for name in ("d_ns", "s_ns", "s_esbs"):
        lo, hi = d[f"{name}_ci_um"]
        assert lo <= truth[name] <= hi, (name, d[f"{name}_um"], truth[name])


def test_fit_of_a_dense_30_tune_sweep_finds_the_true_basin(cov):
    """A real sweep's layout (30 tunes at 1 µm steps): the best-scored start lies in a false basin
    (k* 625 N/m against the true 1397, χ²ᵣ 1.43 — 20 σ off, yet under the threshold 2); refining the
    best few starts finds the truth. χ²ᵣ within 6 √(2/dof) of 1, k* within 4 standard errors."""
    spec, vi = cov.simulated_spectrogram(0, positions_um=np.arange(30.0))
    d = fit_sweep(spec, ns.preset("multi75e-g")).to_dict()
    assert d["ok"], d["reasons"]
    assert abs(d["chi2_reduced"] - 1) < 6 * math.sqrt(2 / d["dof"])
    k_true = vi.contact(1000.0, drift=False).normal_stiffness
    assert abs(d["k_star_n_per_m"] - k_true) < 4 * d["k_star_n_per_m"] * d["stderr"]["ln_k_0"]  # a per-tune k*'s error: looser than the mean's


def test_fit_that_does_not_describe_the_data_says_so(virtual_fit):
    """A 25° phase error on every other tune (a detector the model knows nothing of) → χ²ᵣ reason."""
    spec = virtual_fit[0].copy(deep=True)
    r = spec["response"].values.copy()
    r[::2] *= np.exp(1j * math.radians(25.0))
    spec["response"].values[:] = r
    d = fit_sweep(spec, ns.preset("multi75e-g")).to_dict()
    assert d["ok"] is False and any("χ²ᵣ" in m for m in d["reasons"])


def test_fit_coverage_small_n(cov):
    """Issue #10: the coverage study with small N never drops below 0.8 (nominal 0.95)."""
    res = cov.coverage(5)
    for name, v in res.items():
        assert v["n"] == 5 and v["coverage"] >= 0.8, (name, v)


# -- the realistic preset and resume ----------------------------------------------------------


def test_realistic_preset_looks_like_the_real_files():
    vi = VirtualInstrument(realistic_config())
    t = vi.truth(1000.0, (0.0, 29.0))
    assert 357e3 <= t["f_cr_hz"] <= 359e3 and 260 <= t["q_factor"] <= 300
    assert vi.tune_window_hz == (254.12e3, 449.19e3) and vi.tune_points == 992
    vi.set_load(1000.0)
    vi.move_laser(0.0)
    inv0 = vi.invols()
    vi.move_laser(29.0)
    assert 0.10 < 1 - vi.invols() / inv0 < 0.25  # the log's InvOLS falls 18 % over 29 µm
    # the tunes carry the real files' signal-proportional noise (0.64–0.71 %), measured back the same way
    from nullspot.experiment.noise import tune_noise

    spec = vi.sweep_spectrogram(1000.0, [0.0, 6.0, 12.0])
    f0 = t["f_cr_hz"]
    tn = tune_noise(spec["frequency"].values, spec["response"].values, (f0 - 5 * f0 / 272, f0 + 5 * f0 / 272))
    assert np.all((tn.relative > 0.0035) & (tn.relative < 0.0095)), tn.relative  # ±45 %: one tune each


def test_resume_reproduces_the_uninterrupted_run(tmp_path):
    pos = [0.0, 4.0, 8.0]
    acquire(VirtualInstrument(realistic_config(seed=3)), [1000.0], pos, tmp_path / "full", image_lines=2,
            image_points=8)
    with pytest.raises(Exception):
        acquire(VirtualInstrument(realistic_config(seed=3, fail_at_step=3)), [1000.0], pos, tmp_path / "cut",
                image_lines=2, image_points=8)
    acquire(VirtualInstrument(realistic_config(seed=3)), [1000.0], pos, tmp_path / "cut", resume=True,
            image_lines=2, image_points=8)
    for f in sorted((tmp_path / "full" / "L1000nN").glob("Tune*.txt")):
        assert f.read_bytes() == (tmp_path / "cut" / "L1000nN" / f.name).read_bytes(), f.name


# -- bad input through the CLI ------------------------------------------------------------------


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    run = tmp_path_factory.mktemp("fitcli") / "run"
    acquire(VirtualInstrument(realistic_config(seed=1, stiffness_drift_per_um=0.0)), [1000.0], [0.0, 10.0, 20.0, 28.0],
            run, image_lines=2, image_points=8)
    return run / "L1000nN"


def _one_error(capsys, argv) -> str:
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and err[0].startswith("error: "), (rc, err)
    return err[0]


def test_bad_input_fewer_than_three_positions(capsys, folder, tmp_path):
    two = tmp_path / "two"
    two.mkdir()
    for f in sorted(folder.glob("Tune*.txt"))[:2]:
        shutil.copy(f, two)
    assert "≥ 3 positions" in _one_error(capsys, ["fit-sweep", str(two)])


def test_bad_input_tunes_with_different_windows(capsys, folder, tmp_path):
    from nullspot.experiment.io.igor_text import read_tune, write_tune

    odd = tmp_path / "odd"
    shutil.copytree(folder, odd)
    f = sorted(odd.glob("Tune*.txt"))[1]
    t = read_tune(f)
    write_tune(f, t["frequency"].values[:-50], t["amplitude"].values[:-50], t["phase"].values[:-50],
               note=t.attrs.get("note", {}))
    assert "frequency window" in _one_error(capsys, ["fit-sweep", str(odd)])


def test_bad_input_log_not_matching_the_files(capsys, folder, tmp_path):
    bad = tmp_path / "badlog"
    shutil.copytree(folder, bad)
    log = next(bad.glob("LaserSweep_log*.csv"))
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:3]) + "\n")  # two rows for four tunes
    assert "log" in _one_error(capsys, ["fit-sweep", str(bad)])


def test_bad_input_probe_file_makes_the_resonance_unreachable(capsys, folder, tmp_path):
    probe = tmp_path / "p40.toml"
    probe.write_text(ns.dump_probe(ns.preset("multi75e-g").replace(free_resonance=40e3)))
    msg = _one_error(capsys, ["fit-sweep", str(folder), "--probe-file", str(probe)])
    assert "cannot be reached" in msg and "probe" in msg


def test_fit_sweep_cli_json_and_png(capsys, folder, tmp_path):
    png = tmp_path / "fit.png"
    rc = main(["fit-sweep", str(folder), "--json", "--png", str(png)])
    d = json.loads(capsys.readouterr().out)
    assert set(CONTRACT) <= set(d) and (rc == 0) == d["ok"]
    assert png.stat().st_size > 10_000


def test_fit_error_on_a_spectrogram_without_three_positions(virtual_fit):
    with pytest.raises(FitError, match="≥ 3 positions"):
        fit_sweep(virtual_fit[0].isel(position=slice(0, 2)), ns.preset("multi75e-g"))


# -- the real sample ----------------------------------------------------------------------------


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared real-instrument sample absent")
def test_shared_sample_resonance_within_one_line_width(capsys):
    rc = main(["fit-sweep", str(SHARED), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert set(CONTRACT) <= set(d) and (rc == 0) == d["ok"]
    assert d["chi2_reduced"] > 0 and all(s > 0 for s in d["noise_sigma"])
    for f_m, q_m in zip(d["measured_resonance_hz"], d["measured_q"]):
        assert 357e3 <= f_m <= 359.5e3
    assert not any("line width" in r for r in d["reasons"]), d["reasons"]
    if not d["ok"]:
        assert d["reasons"]


# -- calibrate --f2-khz ---------------------------------------------------------------------------


def test_f2_a_little_below_the_uniform_beam_ratio_is_taper_not_an_error():
    r = calibrate_free(ns.preset("multi75e-g"), 75e3, 75e3 * 6.2667)
    assert r["tip_mass_kg"] == 0.0 and -1e-3 < r["mode_ratio_mismatch"] < 0


def test_calibrate_uncertainty_matches_the_closed_form(capsys):
    """Without f2 the lever mass is m ∝ EI/f1² (Eq. S1 modes): σ_m/m = 2 σ_f1/f1."""
    assert main(["calibrate", "--f1-khz", "75", "--f2-khz", "470.0", "--f1-se-khz", "0.3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["mass_ng_se"] / d["mass_ng"] == pytest.approx(2 * 0.3 / 75, rel=0.02)
    assert main(["calibrate", "--f1-khz", "75", "--f1-se-khz", "-1"]) != 0
    assert "--f1-se-khz" in capsys.readouterr().err


# -- a spot that reaches past the free end (issue #10: a false minimum at 4000 nN) -----------------


def test_fit_with_the_spot_crossing_the_free_end_finds_the_truth():
    """The default preset at 4000 nN, tunes at 14–34 µm with the stage origin 35 µm from the free
    end: the outer tunes' spots reach past the end. With samples dropping out of the spot one at a
    time, χ² was a staircase in the origin and the fit stopped on a false step (k* +15 %, f_free
    −0.5 %, origin +0.21 µm, resonance and null still in place). The truth must come back within
    4 standard errors, with χ²ᵣ at the noise (±6·√(2/dof))."""
    vi = VirtualInstrument(VirtualConfig(seed=0))
    f_cr = vi.truth(4000.0, (0.0, 30.0))["f_cr_hz"]
    spec = vi.sweep_spectrogram(4000.0, np.arange(14.0, 34.1, 2.0), window_hz=(f_cr - 60e3, f_cr + 60e3), points=1000)
    d = fit_sweep(spec, ns.preset("multi75e-g")).to_dict()
    assert d["ok"], d["reasons"]
    assert abs(d["chi2_reduced"] - 1) < 6 * math.sqrt(2 / d["dof"])
    k_true = vi.contact(4000.0, drift=False).normal_stiffness
    assert abs(math.log(d["k_star_n_per_m"] / k_true)) < 4 * d["stderr"]["ln_k_0"]
    assert abs(math.log(d["f_free_hz"] / 75e3)) < 4 * d["stderr"]["ln_f_free"]
    assert abs(d["origin_from_end_um"] - 35.0) < 4 * d["stderr"]["origin_um"]


def test_detected_signal_is_continuous_as_the_spot_crosses_the_free_end():
    """Moving the spot centre by 10 nm changes the detected signal by ~10 nm × its slope, also where
    spot samples leave the lever, never by a sample's share of the spot (the boolean cut made steps
    13× the typical one here)."""
    from nullspot.instrument.detection import detect
    from nullspot.instrument.fit import _DRIVES

    p = ns.preset("multi75e-g")
    c = ns.Contact(normal_stiffness=4e3, lateral_ratio=1.0, tip_model="cone-full", normal_damping=1.5e-4)
    xc = p.length - np.arange(3.0e-6, 0.0, -0.01e-6)  # 3 µm → 0 from the end: 12 samples leave
    z = detect(p, c, "m4", "displacement", 4.0, [30e3], xc, _DRIVES)["p"][0]
    step = np.abs(np.diff(z)) / np.max(np.abs(z))
    assert np.max(step) < 2 * np.median(step)


@pytest.mark.parametrize("args, words", [
    (["fit-sweep", ".", "--detection", "tip"], ["--detection must be one of displacement, slope", "'tip'"]),
    (["fit-sweep", ".", "--spot-um", "0"], ["--spot-um must be positive (µm)", "'0'"]),
    (["fit-sweep", ".", "--png", "fit.jpg"], ["--png must end in .png"]),
    (["calibrate", "--f1-khz", "-75"], ["--f1-khz must be positive (kHz)"]),
    (["calibrate", "--f1-khz", "75", "--q1", "0"], ["--q1 must be positive"]),
    (["calibrate", "--f1-khz", "75", "--qcr-se", "-0.1"], ["--qcr-se must lie in [0, inf)", "'-0.1'"]),
    (["calibrate", "--f1-khz", "75", "--fcr-se-khz", "nan"], ["--fcr-se-khz must be finite"]),
])
def test_options_are_checked_once_by_the_kit_rules(capsys, args, words):
    """fit-sweep and calibrate leave their options to the kit's rules (checked as they are parsed):
    one error line naming the option and its valid values, before anything is read or computed."""
    assert main(args) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    for w in words:
        assert w in lines[0], (w, lines[0])
