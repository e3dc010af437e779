"""Physics out of range (issue #15 item 4): heavy tip masses, overdamped contacts, batch validation.

Each result is checked against an estimate that does not use the solver: Dunkerley's lower bound
and a Rayleigh upper bound for a heavy tip mass, the spring–mass limit, and the sampled response
(no maximum) for an overdamped mode.
"""

import math

import numpy as np
import pytest

import nullspot as ns
from nullspot.errors import ParameterError
from nullspot.resonance import NO_PEAK_NOTE, tip_mass_lower_bound


def _rayleigh_upper_bound(p):
    """Rayleigh quotient (Hz) of the free lever with tip mass, trial shape = static tip load at x_c.

    z(x) = x²(3x_c − x)/6 on [0, x_c] and its tangent beyond; strain energy = z(x_c)²·3EI/x_c³/2.
    Kinetic terms: lever mass (uniform), tip mass at x_c, tip rotary inertia m_T (H/4)².
    Any admissible shape gives an upper bound on the first eigenfrequency.
    """
    L, xc, ei, mt = p.length, p.contact_position, p.flexural_rigidity, p.tip_mass
    x = np.linspace(0.0, L, 20001)
    zc, sc = xc**3 / 3, xc**2 / 2
    z = np.where(x <= xc, x**2 * (3 * xc - x) / 6, zc + sc * (x - xc))
    kinetic = p.lever_mass / L * np.trapezoid(z**2, x) + mt * zc**2 + mt * (p.tip_height / 4) ** 2 * sc**2
    return math.sqrt(3 * ei / xc**3 * zc**2 / kinetic) / (2 * math.pi)


@pytest.mark.parametrize("tip_mass", [1e-11, 1e-9, 1e-7, 1e-6, 1e-4])
def test_heavy_tip_mass_first_mode_between_dunkerley_and_rayleigh(multi75, tip_mass):
    p = multi75.replace(tip_mass=tip_mass)
    f1 = ns.eigenfrequencies(ns.BeamModel(p, ns.Contact(normal_stiffness=0.0), "m3"), 1)[0, 0]
    lower, upper = tip_mass_lower_bound(p), _rayleigh_upper_bound(p)
    # both bounds are rigorous; 1e-9 absorbs the root finder's and the quadrature's rounding
    assert lower * (1 - 1e-9) <= f1 <= upper * (1 + 1e-6), (lower, f1, upper)
    if tip_mass >= 1e-7:  # m_T ≥ 2000 lever masses: the bounds pinch to the spring–mass limit
        assert upper / lower - 1 < 1e-3


@pytest.mark.parametrize("tip_mass,k1", [(1e-9, 10.0), (1e-7, 0.1), (1e-6, 10.0), (1e-4, 100.0)])
def test_heavy_tip_mass_contact_resonance_is_the_spring_mass_mode(multi75, tip_mass, k1):
    """f_CR ≈ √(k/m_T)/2π with k = 3EI/x_c³ + k1·cos²θ (spring along the sample normal, tilt θ).

    The estimate drops the lever's own mass (≤ 5 % of m_T here, ~2.5 % on the frequency) and the
    H-lever-arm coupling of the tilted spring (a few % for soft k1), so ±6 % is stated.
    """
    p = multi75.replace(tip_mass=tip_mass)
    r = ns.contact_resonance(p, ns.Contact(normal_stiffness=k1, normal_damping=0.0), "m3")
    k = 3 * p.flexural_rigidity / p.contact_position**3 + k1 * math.cos(p.tilt) ** 2
    estimate = math.sqrt(k / (p.tip_mass + 0.24 * p.lever_mass)) / (2 * math.pi)
    assert r.undamped_frequency == pytest.approx(estimate, rel=0.06)


def test_overdamped_contact_reports_no_peak(multi75):
    """c1 = 20 µN·s/m, k1 = 4…7 N/m: Q < 1/√2, and the sampled |z(L/2)| indeed has no maximum."""
    ks = np.array([4.0, 5.5, 7.0])
    bm = ns.BeamModel(multi75, ns.Contact(normal_stiffness=5.0, normal_damping=20e-6), "m3", normal_stiffness=ks)
    ops = ns.operating_points_batch(bm)
    for k, o in zip(ks, ops):
        r = o.resonance
        assert r.q_factor < 1 / math.sqrt(2)
        assert math.isnan(r.frequency) and r.note == NO_PEAK_NOTE
        d = o.to_dict()
        assert d["f_cr_hz"] is None and d["f_cr_note"].startswith(NO_PEAK_NOTE)
        # independent check: |z(L/2)| under the piezo drive, sampled densely from 0.05 to 1.6 f_u
        # (the next mode is above 2.5 f_u): it has no interior local maximum
        f = np.linspace(0.05, 1.6, 3000) * r.undamped_frequency
        c = ns.Contact(normal_stiffness=float(k), normal_damping=20e-6)
        z = np.abs(ns.solve(multi75, c, ns.Drive.piezo(), f, [0.5 * multi75.length], "m3", orders=(0,)).z.values[:, 0])
        interior_max = (z[1:-1] > z[:-2]) & (z[1:-1] > z[2:])
        assert not np.any(interior_max), (k, f[1:-1][interior_max])


def test_underdamped_contact_keeps_its_peak(multi75):
    """Q well above 1/√2 (k1 = 30 N/m): f_CR is the sampled maximum of |z(L/2)| to 1e-4."""
    c = ns.Contact(normal_stiffness=30.0, normal_damping=20e-6)
    r = ns.contact_resonance(multi75, c, "m3")
    assert r.q_factor > 1.0 and r.note == ""
    f = np.linspace(0.5, 1.5, 20001) * r.frequency
    z = np.abs(ns.solve(multi75, c, ns.Drive.piezo(), f, [0.5 * multi75.length], "m3", orders=(0,)).z.values[:, 0])
    assert f[np.argmax(z)] == pytest.approx(r.frequency, rel=1e-4)


@pytest.mark.parametrize("field,value", [("normal_stiffness", 1e20), ("lateral_stiffness", 2e15),
                                         ("normal_damping", 1e4), ("lateral_damping", -1.0),
                                         ("normal_stiffness", math.nan)])
def test_batch_and_scalar_contact_share_one_validation(multi75, field, value):
    with pytest.raises(ParameterError) as scalar:
        ns.Contact(**{"normal_stiffness": 1.0, field: value})
    batch = {field: np.array([1.0, value, 2.0])}
    with pytest.raises(ParameterError) as batched:
        ns.BeamModel(multi75, ns.Contact(normal_stiffness=1.0), "m3", **batch)
    assert str(scalar.value) == str(batched.value)
    assert "valid range" in str(batched.value) or "finite" in str(batched.value)


def test_sweep_reports_a_jump_of_the_d_ns(multi75):
    """m2, k2 = 0.5 k1: the D-NS jumps 10.16 → ~0.2 µm near k1 = 22.7 kN/m (issue #15).

    Independent check: at the bracket's middle |z| at f_CR has two local minima in the window,
    near both reported positions — the jump is the global minimum switching between them, not a
    failure of the search.
    """
    from nullspot.studies.sweeps import SweepSpec, stiffness_sweep, transitions_of

    spec = SweepSpec(multi75, ns.Contact(normal_stiffness=1.0), "m2", k2_ratio=0.5)
    ds = stiffness_sweep(spec, np.geomspace(1e4, 5e4, 12), workers=1)
    jumps = [t for t in transitions_of(ds) if t["point"] == "d_ns" and t["event"] == "jump"]
    assert len(jumps) == 1
    j = jumps[0]
    assert j["k1_high"] / j["k1_low"] <= 1.01 + 1e-12
    assert j["k1"] == pytest.approx(22.7e3, rel=0.01)
    assert j["from_end_um_low"] == pytest.approx(10.16, abs=0.05) and j["from_end_um_high"] < 1.0
    for k, key in ((j["k1_low"], "from_end_um_low"), (j["k1_high"], "from_end_um_high")):
        o = ns.operating_points(multi75, ns.Contact(normal_stiffness=k, lateral_ratio=0.5), "m2")
        assert o.d_ns.from_end_um == pytest.approx(j[key], abs=1e-6)
    c = ns.Contact(normal_stiffness=j["k1"], lateral_ratio=0.5)
    f_cr = ns.contact_resonance(multi75, c, "m2").frequency
    x = np.linspace(0.8, 1.0, 4001) * multi75.length
    z = np.abs(ns.solve(multi75, c, ns.Drive.piezo(), [f_cr], x, "m2", orders=(0,)).z.values[0])
    local = np.nonzero((z[1:-1] < z[:-2]) & (z[1:-1] < z[2:]))[0] + 1
    from_end = (multi75.length - x[local]) * 1e6
    for target in (j["from_end_um_low"], j["from_end_um_high"]):
        assert np.min(np.abs(from_end - target)) < 0.5, (from_end, target)
