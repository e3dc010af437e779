"""Studies: each physics claim against an independent calculation or a number the paper states."""

import json
import math

import numpy as np
import pytest

import nullspot as ns
from nullspot.cli import main
from nullspot.errors import NullspotError, ParameterError
from nullspot.studies.calibration import calibrate_cone, rebound_curve
from nullspot.studies.dc_ramp import dc_ramp
from nullspot.studies.design import design_study, parse_axis
from nullspot.studies.maps import frequency_position_map
from nullspot.studies.sensitivity import channel_sensitivities, dho_two_frequency, laser_position_error, obd_calibration


@pytest.fixture(scope="module")
def probe():
    return ns.preset("multi75e-g")


def test_dc_pinch_is_the_desbs(probe):
    # profiles |z_p + ΔV z_es| all cross where z_es = 0: the pinch must equal the directly refined
    # D-ESBS to within the profile grid step (0.11 µm); Fig. S3a's 3.2 µm D-NS offset also holds
    r = dc_ramp(probe, ns.Contact.isotropic(5e3, tip_model="cone-full"), "m4")
    assert abs(r.attrs["pinch_from_end_um"] - r.attrs["d_esbs_from_end_um"]) <= r.attrs["grid_step_um"]
    assert r.attrs["d_ns_from_end_um"] - r.attrs["d_esbs_from_end_um"] == pytest.approx(3.2, abs=0.1)


def test_dho_two_frequency_exact():
    f0, q, a, ph = 312e3, 87.0, 3.5, -40.0

    def h(f):
        return a * np.exp(1j * math.radians(ph)) * f0**2 / (f0**2 - f**2 + 1j * f0 * f / q)

    f1, f2 = 309e3, 314e3
    r = dho_two_frequency(f1, abs(h(f1)), math.degrees(np.angle(h(f1))), f2, abs(h(f2)), math.degrees(np.angle(h(f2))))
    assert r["f0_hz"] == pytest.approx(f0, rel=1e-12)
    assert r["q_factor"] == pytest.approx(q, rel=1e-10)
    assert r["drive_amplitude"] == pytest.approx(a, rel=1e-10)
    assert r["drive_phase_deg"] == pytest.approx(ph, abs=1e-8)
    with pytest.raises(ParameterError):
        dho_two_frequency(f1, 1.0, 0.0, f1, 1.0, 0.0)


def test_dho_on_the_beam_response(probe):
    # tracking the beam's own resonance with two frequencies at ±half a line width recovers f_CR and
    # the eigenvalue Q; the beam is not exactly a DHO (background of other modes), so 1e-4 and 3 %
    c = ns.Contact(normal_stiffness=1e3)
    res = ns.contact_resonance(probe, c, "m3")
    hw = res.frequency / (2 * res.q_factor)
    f = np.array([res.frequency - hw, res.frequency + hw])
    z = ns.solve(probe, c, ns.Drive.piezo(), f, [0.5 * probe.length], "m3", orders=(0,)).z.values[:, 0]
    r = dho_two_frequency(f[0], abs(z[0]), math.degrees(np.angle(z[0])), f[1], abs(z[1]), math.degrees(np.angle(z[1])))
    assert r["f0_hz"] == pytest.approx(res.frequency, rel=1e-4)
    assert r["q_factor"] == pytest.approx(res.q_factor, rel=0.03)


def test_obd_calibration_recovers_static_tip_deflection(probe):
    # a free lever pressed by a force at the contact, nearly static (1 Hz): the optical-lever
    # calibration C(x) = z(x_c)/z'(x) turns the slope anywhere on [0, x_c] into the tip deflection
    free = ns.Contact(normal_stiffness=0.0, normal_damping=0.0)
    x = np.linspace(0.2, 0.95, 7) * probe.contact_position
    ds = ns.solve(probe.replace(tilt=0.0), free, ns.Drive(tip_force=1e-9), [1.0], np.append(x, probe.contact_position), "m3",
                  orders=(0, 1))
    z_tip = ds.z.values[0, -1].real
    apparent = ds.dz_dx.values[0, :-1].real * obd_calibration(probe, x)
    np.testing.assert_allclose(apparent, z_tip, rtol=1e-6)
    assert obd_calibration(probe, np.array([probe.contact_position]))[0] == pytest.approx(2 * probe.contact_position / 3)


def test_channel_sensitivity_units(probe):
    c = ns.Contact.isotropic(1e4, tip_model="cone-full")
    s = channel_sensitivities(probe, c, [30e3], [0.5 * probe.length], "m4")
    direct = ns.solve(probe, c, ns.Drive(tip_force=2e-9), [30e3], [0.5 * probe.length], "m4").z.values[0, 0]
    assert s.displacement.sel(channel="f0").values[0, 0] == pytest.approx(direct / 2e-9 * 1e-9 / 1e-12, rel=1e-12)
    assert list(s.unit.values) == ["pm/pm", "pm/pm", "pm/nN", "pm/V^2", "pm/pm", "pm/nN"]


def test_laser_position_error(probe):
    r = laser_position_error(probe, ns.Contact.isotropic(1e4, tip_model="cone-full"), "m4")
    err = r.es_error_pm_per_v.values.real
    x_um = r.x.values * 1e6
    i = np.argmin(np.abs(err))
    # gradient equals the centred difference of the electrostatic error; spot averaging is symmetric
    fd = (err[i + 1] - err[i - 1]) / (x_um[i + 1] - x_um[i - 1])
    assert r.es_error_gradient_pm_per_v_per_um.values[i] == pytest.approx(fd, rel=1e-9)
    ops = ns.operating_points(probe, ns.Contact.isotropic(1e4, tip_model="cone-full"), "m4")
    assert r.x_over_l.values[i] == pytest.approx(ops.d_esbs.x_over_l, abs=3e-4)  # grid step 2.5e-4 L


def test_design_statements_fig_s11(probe):
    # "the D-NS is tilt-independent ... zero tilt brings them within ≈0.4 µm"
    tilt = design_study(probe, {"tilt": np.radians([0.0, 5.0, 11.0, 20.0])}, workers=1)
    assert np.ptp(tilt.d_ns_from_end_um.values) < 0.01
    assert abs(tilt.separation_um.values[0]) == pytest.approx(0.4, abs=0.05)
    # "an interior D-ESBS exists only for Δx ≳ 2 µm": we find the threshold at ≈ 1.5 µm
    setbacks = np.arange(0.5, 4.01, 0.25) * 1e-6
    kinds = design_study(probe, {"tip_setback": setbacks}, workers=1).d_esbs_kind.values
    first = setbacks[np.argmax(kinds == "interior")]
    assert np.all(kinds[setbacks < first] != "interior") and np.all(kinds[setbacks >= first] == "interior")
    assert 1.0e-6 <= first <= 2.5e-6
    # "the tip-height dependence has a shallow minimum near H ≈ 10–12 µm"
    h = np.arange(4, 31, 2) * 1e-6
    sep = np.abs(design_study(probe, {"tip_height": h}, workers=1).separation_um.values)
    assert 9e-6 <= h[np.nanargmin(sep)] <= 13e-6


def test_design_grid_and_bad_axis(probe):
    ds = design_study(probe, {"tilt": np.radians([0, 10]), "tip_height": np.array([8e-6, 12e-6, 16e-6])}, workers=1)
    assert ds.separation_um.dims == ("tilt", "tip_height") and ds.separation_um.shape == (2, 3)
    with pytest.raises(ParameterError, match="not a probe parameter"):
        design_study(probe, {"colour": [1.0]})
    with pytest.raises(ParameterError, match="not a probe parameter"):
        parse_axis("colour_um=1:2:3")
    assert parse_axis("tilt_deg=0:10:3")[0] == "tilt"
    # an invalid combination (setback ≥ length) is reported per point, not raised
    bad = design_study(probe, {"tip_setback": np.array([5e-6, 300e-6])}, workers=1)
    assert bad.error.values[0] == "" and "tip_setback" in str(bad.error.values[1])


def test_rebound_calibration(probe):
    # Fig. S10a: rebound vs k2 coincides for k* = 1e5 and 1e6 (compliance-limited), and the solved
    # k2 reproduces the target. DISAGREEMENT (documented): the paper reads k_cone ≈ 2 kN/m off its FE
    # rebound 0.17; in this beam model the scalar spring giving 0.17 is ≈ 0.95 kN/m and the explicit
    # cone ≈ 0.37 kN/m. We keep the paper's 2 kN/m as the m4 default and report ours.
    k2 = np.geomspace(100, 1e4, 5)
    a = rebound_curve(probe, 1e5, k2, "k2").rebound.values
    b = rebound_curve(probe, 1e6, k2, "k2").rebound.values
    np.testing.assert_allclose(a, b, rtol=0.05)
    cal = calibrate_cone(probe, 0.17, 1e5, "k2")
    assert cal["rebound"] == pytest.approx(0.17, abs=1e-6)
    assert 500 < cal["value_n_per_m"] < 2000
    with pytest.raises(NullspotError, match="no kcone"):
        calibrate_cone(probe, 0.9, 1e5, "kcone")


def test_fig_s17_tradeoff(probe):
    # "When the model matches the observed rebound, the predicted separation is only 0.03–0.2 µm;
    # a separation near 3 µm appears only for an almost rigid contact that suppresses the rebound"
    r = rebound_curve(probe, 1e5, np.geomspace(30, 3e6, 30), "k2")
    reb, sep = r.rebound.values, r.separation_um.values
    near = np.abs(reb - 0.17) < 0.03
    assert near.any() and np.all(sep[near] <= 0.25)
    assert np.all(reb[sep >= 3.0] < 0.02)


def test_map_markers(probe):
    c = ns.Contact.isotropic(1e4, tip_model="cone-full")
    ds = frequency_position_map(probe, c, "m4", n_frequencies=41, n_positions=101)
    ops = ns.operating_points(probe, c, "m4")
    assert ds.attrs["f_cr_hz"] == pytest.approx(ops.resonance.frequency)
    assert ds.attrs["d_ns_x_over_l"] == pytest.approx(ops.d_ns.x_over_l)
    # the resonance ridge: at mid-lever the largest slope response is at the row nearest f_CR
    i = int(np.argmax(ds.z_amplitude.values[:, 50]))
    assert abs(ds.frequency.values[i] - ops.resonance.frequency) <= np.diff(ds.frequency.values)[0]
    with pytest.raises(ParameterError):
        frequency_position_map(probe, c, "m4", f_range=(5e5, 1e5))


@pytest.mark.parametrize("cmd", [
    ["map", "--k1", "1e4", "--n-frequencies", "21", "--json"],
    ["dc-ramp", "--json"],
    ["design", "--vary", "tilt_deg=0:20:3", "--json", "--workers", "1"],
    ["calibrate-cone", "--vary", "k2", "--json"],
    ["benchmark-models", "--k1-range", "1e2:1e8:8", "--json"],
])
def test_study_cli_json(capsys, cmd, tmp_path):
    code = main(cmd + ["--out", str(tmp_path / "o.nc")] if cmd[0] != "calibrate-cone" else cmd)
    out = capsys.readouterr().out
    assert code == 0
    json.loads(out)
    if cmd[0] != "calibrate-cone":
        assert (tmp_path / "o.nc").exists()


@pytest.mark.parametrize("cmd,words", [
    (["design", "--vary", "colour=1:2:3"], "not a probe parameter"), (["design", "--vary", "tilt_deg=1:2"], "design axis"), (["design", "--vary", "colour_um=1:2:3"], "not a probe parameter"),
    (["map", "--f-range-khz", "500:100"], "MIN < MAX"), (["dc-ramp", "--bias-range", "6:-6:5"], "MIN < MAX"),
    (["calibrate-cone", "--target-rebound", "1.5"], "--target-rebound"), (["figures", "--out", "/tmp/x", "--only", "fig99"], "unknown figure"),
    (["benchmark-models", "--k1-range", "1e9:1e2:5"], "inverted"),
])
def test_study_cli_bad_input(capsys, cmd, words):
    code = main(cmd)
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1 and words in err[0], err


def _small_studies(probe):
    from nullspot.studies.benchmark import fold_study, four_model_benchmark
    from nullspot.studies.budget import error_budget
    from nullspot.studies.maps import normalized_profiles
    from nullspot.studies.sweeps import SweepSpec, stiffness_sweep

    c = ns.Contact.isotropic(1e4, tip_model="cone-full")
    k = np.geomspace(1e3, 1e5, 3)
    return {
        "stiffness_sweep": stiffness_sweep(SweepSpec(probe, c, "m4", k2_ratio=1.0, refine=False), k, workers=1),
        "frequency_position_map": frequency_position_map(probe, c, "m4", n_frequencies=5, n_positions=11),
        "normalized_profiles": normalized_profiles(probe, [1e3, 1e4], "m4", n_positions=21),
        "four_model_benchmark": four_model_benchmark(probe, k, ratios=(0.85,)),
        "fold_study": fold_study(probe, k),
        "design_study": design_study(probe, {"tilt": np.radians([0.0, 11.0])}, c, workers=1),
        "dc_ramp": dc_ramp(probe, c, "m4", n_positions=101),
        "rebound_curve": rebound_curve(probe, 1e5, k, "k2"),
        "error_budget": error_budget(probe, {"length": 1e-6}, samples=2, workers=1),
        "channel_sensitivities": channel_sensitivities(probe, c, [30e3], [0.5 * probe.length], "m4"),
        "laser_position_error": laser_position_error(probe, c, "m4", x_over_l=np.linspace(0.9, 1.0, 11)),
    }


def test_every_study_labels_its_result_the_same_way(probe, tmp_path):
    # issue #14: one helper attaches probe/contact/drive/model provenance and units to every Dataset
    from nullspot.store import write_netcdf

    results = _small_studies(probe)
    assert len(results) == 11
    for name, ds in results.items():
        assert ds.attrs["probe_length"] == probe.length and ds.attrs["probe_name"] == probe.name, name
        assert "nullspot_version" in ds.attrs and "model" in ds.attrs, name
        assert not [v for v in ds.variables if "units" not in ds[v].attrs], name
        with __import__("xarray").open_dataset(write_netcdf(ds, tmp_path / f"{name}.nc")) as back:
            assert back.attrs["probe_length"] == probe.length
    for name in ("stiffness_sweep", "frequency_position_map", "design_study", "dc_ramp", "laser_position_error"):
        assert "contact_normal_stiffness" in results[name].attrs, name
    assert results["dc_ramp"].attrs["drive_sample_normal"] == 3e-12


def test_units_by_name_and_unknown_unit():
    import xarray as xr

    from nullspot.studies.provenance import unit_for, with_units

    assert [unit_for(n) for n in ("d_ns_from_end_um", "f_cr_hz", "d_esbs_kind", "x_over_l", "gradient_pct_per_um")] == \
        ["um", "Hz", "1", "1", "%/um"]
    with pytest.raises(RuntimeError, match="colour"):
        with_units(xr.Dataset({"colour": ("i", [1.0])}))
