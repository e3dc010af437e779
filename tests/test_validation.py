"""Bad input gets a clear nullspot error naming the parameter; fuzzing finds no other failure."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nullspot as ns
from nullspot.errors import NullspotError, ParameterError

GOOD = dict(length=225e-6, width=28e-6, tip_height=12e-6, tilt=math.radians(11), tip_setback=10.9e-6,
            spring_constant=2.8, free_resonance=75e3)


@pytest.mark.parametrize("field,value,words", [
    ("length", -1e-6, "length"), ("length", 0.0, "length"), ("width", 0.0, "width"),
    ("tip_height", -1e-6, "tip_height"), ("tilt", math.radians(90), "tilt"),
    ("tilt", math.radians(-95), "tilt"), ("tip_setback", 225e-6, "tip_setback"),
    ("tip_setback", 300e-6, "tip_setback"), ("tip_setback", -1e-6, "tip_setback"),
    ("spring_constant", 0.0, "spring_constant"), ("free_resonance", -5.0, "free_resonance"),
    ("length", float("nan"), "length"), ("width", float("inf"), "width"),
    ("air_damping", -1.0, "air_damping"), ("tip_mass", -1e-12, "tip_mass"),
    ("length", "abc", "length"),
])
def test_probe_rejects(field, value, words):
    with pytest.raises(ParameterError, match=words):
        ns.Probe(**{**GOOD, field: value})


def test_probe_mass_xor_frequency():
    with pytest.raises(ParameterError, match="exactly one"):
        ns.Probe(**{**GOOD, "mass": 5e-11})
    kw = dict(GOOD)
    kw.pop("free_resonance")
    with pytest.raises(ParameterError, match="exactly one"):
        ns.Probe(**kw)


def test_probe_message_names_range():
    with pytest.raises(ParameterError) as exc:
        ns.Probe(**{**GOOD, "tip_setback": 300e-6})
    assert "tip_setback" in str(exc.value) and "[0, 0.000225)" in str(exc.value)


@pytest.mark.parametrize("kwargs,words", [
    (dict(normal_stiffness=-1.0), "k1"), (dict(normal_stiffness=float("nan")), "k1"),
    (dict(normal_stiffness=1.0, lateral_stiffness=-2.0), "k2"),
    (dict(normal_stiffness=1.0, lateral_ratio=-0.1), "k2/k1"),
    (dict(normal_stiffness=1.0, normal_damping=-1e-6), "c1"),
    (dict(normal_stiffness=1.0, lateral_damping=float("inf")), "c2"),
    (dict(normal_stiffness=1.0, tip_model="soft"), "tip_model"),
    (dict(normal_stiffness=1.0, cone_lateral_stiffness=0.0), "k_cone"),
    (dict(normal_stiffness=1.0, lateral_stiffness=1.0, lateral_ratio=1.0), "not both"),
    (dict(normal_stiffness=1.0, sample_slope=2.0), "psi"),
])
def test_contact_rejects(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        ns.Contact(**kwargs)


@pytest.mark.parametrize("kwargs,words", [
    (dict(sample_normal=float("nan")), "sample_normal"), (dict(relative_permittivity=0.0), "relative_permittivity"),
    (dict(overhang_width_ratio=-1.0), "overhang_width_ratio"), (dict(ac_voltage=float("inf")), "ac_voltage"),
])
def test_drive_rejects(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        ns.Drive(**kwargs)


def test_solver_rejects_bad_frequencies_and_positions(multi75):
    c = ns.Contact(normal_stiffness=1500.0)
    d = ns.Drive.piezo()
    for freqs, words in (([], "empty"), ([np.nan], "finite"), ([-1.0], "> 0"), ([0.0], "> 0"),
                         ([1e9], "validated range"), ([[1e3, 2e3]], "1-D")):
        with pytest.raises(ParameterError, match=words):
            ns.solve(multi75, c, d, freqs)
    with pytest.raises(ParameterError, match="on the lever"):
        ns.solve(multi75, c, d, [1e3], x=[-1e-6])
    with pytest.raises(ParameterError, match="on the lever"):
        ns.solve(multi75, c, d, [1e3], x=[1e-3])
    with pytest.raises(ParameterError, match="zero in every channel"):
        ns.solve(multi75, c, ns.Drive(), [1e3])
    with pytest.raises(ParameterError, match="model"):
        ns.solve(multi75, c, d, [1e3], model="m5")
    with pytest.raises(ParameterError, match="gap"):
        ns.solve(multi75.replace(tip_height=0.0), c, ns.Drive.body_electrostatic(), [1e3])
    with pytest.raises(ParameterError, match="window"):
        ns.operating_points(multi75, c, displacement_window=(0.9, 0.8))
    with pytest.raises(ParameterError, match="quasistatic"):
        ns.operating_points(multi75, c, quasistatic_hz=-1)


def test_batch_rejects_negative_stiffness(multi75):
    with pytest.raises(ParameterError, match="normal_stiffness"):
        ns.BeamModel(multi75, ns.Contact(normal_stiffness=1.0), "m3", normal_stiffness=np.array([1.0, -2.0]))


def test_no_contact_resonance_without_piezo_coupling(multi75):
    with pytest.raises(ns.ResonanceNotFoundError, match="k1"):
        ns.contact_resonance(multi75, ns.Contact(normal_stiffness=0.0, normal_damping=0.0))


def test_errors_subclass_the_matching_builtin(multi75):
    import nullspot.errors as errors

    assert issubclass(ns.FrequencyRangeError, ParameterError) and issubclass(ParameterError, ValueError)
    assert issubclass(ns.ResonanceNotFoundError, NullspotError) and issubclass(ns.ResonanceNotFoundError, RuntimeError)
    from nullspot.resonance import ResonanceNotFoundError
    from nullspot.solver import FrequencyRangeError

    # each error lives beside its concept (errors.py imports nothing back up) and is public at the top
    assert FrequencyRangeError is ns.FrequencyRangeError and issubclass(FrequencyRangeError, errors.ParameterError)
    assert ResonanceNotFoundError is ns.ResonanceNotFoundError and issubclass(ResonanceNotFoundError, RuntimeError)
    assert not hasattr(errors, "FrequencyRangeError")
    bm = ns.BeamModel(multi75, ns.Contact(normal_stiffness=1e3), "m3")
    with pytest.raises(ParameterError, match="n_modes"):
        ns.eigenfrequencies(bm, 7)
    with pytest.raises(ParameterError, match="mode"):
        ns.resonances(bm, mode=4)
    with pytest.raises(ns.FrequencyRangeError, match="Hz"):
        bm.check_frequencies(np.array([2 * np.pi * 1e9]))


def test_batch_subset_and_undamped_copy(multi75):
    ks = np.array([1e2, 1e4, 1e6])
    bm = ns.BeamModel(multi75, ns.Contact(normal_stiffness=1.0, lateral_ratio=0.5), "m3", normal_stiffness=ks,
                      lateral_stiffness=0.5 * ks)
    assert bm.batch_size == 3
    sub = bm.subset(np.array([2, 0, 0]))
    assert sub.batch_size == 3
    np.testing.assert_array_equal(sub.k1, ks[[2, 0, 0]])
    np.testing.assert_array_equal(sub.k2, 0.5 * ks[[2, 0, 0]])
    f = ns.resonances(sub)[0].frequency
    single = ns.contact_resonance(multi75, ns.Contact(normal_stiffness=1e6, lateral_stiffness=5e5)).frequency
    assert f == pytest.approx(single, rel=1e-12)  # batched and single searches differ by rounding only
    u = bm.undamped()
    assert u.probe.air_damping == 0 and np.all(u.c1 == 0) and np.all(u.c2 == 0)
    np.testing.assert_array_equal(u.k1, bm.k1)
    assert all(r.q_factor > 1e12 for r in ns.resonances(u))  # inf up to rounding of Im ω* (~1e-15 Hz)


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    length=st.one_of(st.floats(50e-6, 500e-6), finite),
    setback=st.one_of(st.floats(0, 40e-6), finite),
    height=st.one_of(st.floats(0, 30e-6), finite),
    tilt_deg=st.one_of(st.floats(-20, 30), finite),
    k=st.one_of(st.floats(0.1, 50), finite),
    k1=st.one_of(st.floats(0, 1e12), finite),
    ratio=st.floats(0, 2),
    tip=st.sampled_from(["rigid", "cone-scalar", "cone-full"]),
    model=st.sampled_from(["m1", "m2", "m3", "m4"]),
    freq=st.one_of(st.floats(1.0, 3e6), finite),
)
def test_fuzz_solver(length, setback, height, tilt_deg, k, k1, ratio, tip, model, freq):
    try:
        probe = ns.Probe(length=length, width=28e-6, tip_height=height, tilt=math.radians(tilt_deg),
                         tip_setback=setback, spring_constant=k, free_resonance=75e3)
        contact = ns.Contact(normal_stiffness=k1, lateral_ratio=ratio, tip_model=tip)
        drive = ns.Drive.piezo() + ns.Drive.body_electrostatic()
        ds = ns.solve(probe, contact, drive, [freq], np.linspace(0, probe.length, 21), model)
    except NullspotError:
        return
    for name in ("z", "dz_dx", "d2z_dx2", "d3z_dx3"):
        assert np.all(np.isfinite(ds[name].values)), name


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(k1=st.floats(1.0, 1e12), ratio=st.sampled_from([0.0, 0.4, 1.0]), model=st.sampled_from(["m1", "m2", "m3", "m4"]),
       c1=st.sampled_from([0.0, 20e-6, 1e-3]))
def test_fuzz_operating_points(multi75, k1, ratio, model, c1):
    try:
        ops = ns.operating_points(multi75, ns.Contact(normal_stiffness=k1, lateral_ratio=ratio, normal_damping=c1), model)
    except NullspotError:
        return
    d = ops.to_dict()
    if d["f_cr_hz"] is None:  # overdamped (issue #15): no peak, said so instead of a number
        assert d["q_factor"] < 1 / math.sqrt(2) and d["f_cr_note"].startswith("no resonance peak")
    else:
        assert math.isfinite(d["f_cr_hz"]) and d["f_cr_hz"] > 0
    for key in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
        p = d[key]
        assert p["kind"] in ("interior", "boundary", "none")
        if p["kind"] != "none":
            assert 0.0 <= p["x_over_l"] <= 1.0 and 0.0 <= p["depth"] <= 1.0
