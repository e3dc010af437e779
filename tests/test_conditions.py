"""Jump and free-end conditions (Eq. S10) evaluated from the returned fields, with T, X, U, R_M,
R_F written out from Eqs. S6–S9 in the test (not taken from the solver)."""

import math

import numpy as np
import pytest

import nullspot as ns
from nullspot.drive import unit_amplitudes


def aux(probe, contact, omega):
    """Bradler's T, X, U, R_M, R_F (Eqs. S6–S9) for unit d1 and the rigid tip."""
    ei, H = probe.flexural_rigidity, probe.tip_height
    th = probe.tilt + contact.sample_slope
    s, c = math.sin(th), math.cos(th)
    k1c = contact.normal_stiffness + 1j * omega * contact.normal_damping
    k2c = contact.k2 + 1j * omega * contact.lateral_damping
    a4L_mt = probe.lever_mass / (ei * probe.length) * (omega**2 - 1j * probe.air_damping * omega) * probe.length * probe.tip_mass / probe.lever_mass
    T = H**2 / ei * (k1c * s * s + k2c * c * c) - (H / 4) ** 2 * a4L_mt
    X = H / ei * s * c * (k2c - k1c)
    U = 1 / ei * (k1c * c * c + k2c * s * s) - a4L_mt
    fv, fl = k1c * 1.0, 0.0
    RM = H / ei * (c * fl - s * fv)
    RF = -1 / ei * (c * fv + s * fl)
    return T, X, U, RM, RF


@pytest.mark.parametrize("k1", [1.0, 1e2, 1e4, 1e6, 1e9, 1e12])
@pytest.mark.parametrize("freq", [30e3, "cr", 2.0e6])
def test_jump_conditions_m3(multi75, k1, freq):
    probe = multi75.replace(tip_mass=1e-12)
    contact = ns.Contact(normal_stiffness=k1, lateral_ratio=0.5, sample_slope=0.03)
    if freq == "cr":
        freq = ns.contact_resonance(probe, contact, "m3").natural_frequency  # f_CR, or |ω*|/2π if overdamped
    omega = 2 * math.pi * freq
    bm = ns.BeamModel(probe, contact, "m3")
    xc = probe.contact_position / probe.length
    amps = unit_amplitudes("d1")
    left = bm.point_fields(omega, np.array([xc]), amps)[:, 0]
    right = bm.point_fields(omega, np.array([xc * (1 + 1e-15) + 1e-15]), amps)[:, 0]
    # the right limit: evaluate the overhang expansion at ξ → 0⁺ (1e-15 L changes z‴ by ~1e-15)
    end = bm.point_fields(omega, np.array([1.0]), amps)[:, 0]
    z, dz, d2l, d3l = left
    d2r, d3r = right[2], right[3]
    T, X, U, RM, RF = aux(probe, contact, omega)
    m_terms = [d2l, d2r, T * dz, X * z, RM]
    f_terms = [d3l, d3r, U * z, X * dz, RF]
    moment = d2l - d2r + T * dz + X * z - RM
    shear = d3l - d3r - U * z - X * dz - RF
    # residuals relative to the largest term of each equation: ≤ 1e-9 (issue #2)
    assert abs(moment) <= 1e-9 * max(abs(t) for t in m_terms)
    assert abs(shear) <= 1e-9 * max(abs(t) for t in f_terms)
    f = bm.fields(omega, np.linspace(0, 1, 401), amps[None])
    zmax, dzmax, curv, third = (np.abs(f[j]).max() for j in range(4))
    # continuity of z and z′ across x_c (the right point is 2e-15 L beyond it); the two sides are
    # summed differently, so they agree to the solver's precision ~1e-16·e^{|α|L} (≤ 1e-11 here)
    assert abs(right[0] - z) <= 1e-10 * zmax and abs(right[1] - dz) <= 1e-10 * dzmax
    assert abs(end[2]) <= 1e-9 * curv
    assert abs(end[3]) <= 1e-9 * third


@pytest.mark.parametrize("k", [1e2, 1e5, 1e12])
def test_free_end_m4_and_clamp(multi75, k):
    bm = ns.BeamModel(multi75, ns.Contact.isotropic(k), "m4")
    x = np.linspace(0, 1, 601)
    f = bm.fields(2 * math.pi * np.array([30e3, 440e3]), x, np.array([ns.Drive(sample_normal=3e-12, tip_force=1e-10, ac_voltage=1.0, potential_difference=1.0, tip_lateral_force=2e-10).amplitudes()]))
    for j in (2, 3):
        scale = np.abs(f[j]).max(axis=-1)
        assert np.all(np.abs(f[j][..., -1]) <= 1e-9 * scale)
    for j in (0, 1):  # clamp
        assert np.all(np.abs(f[j][..., 0]) <= 1e-12 * np.abs(f[j]).max(axis=-1))


def test_m2_violates_free_end(multi75):
    # the legacy cubic tail carries the contact curvature and shear: |z″(L)|, |z‴(L)| are O(1)
    contact = ns.Contact(normal_stiffness=1e4, lateral_ratio=0.85, normal_damping=0)
    f_cr = ns.contact_resonance(multi75, contact, "m2").frequency
    bm = ns.BeamModel(multi75, contact, "m2")
    x = np.linspace(0, 1, 601)
    f = bm.fields(2 * math.pi * f_cr, x, unit_amplitudes("d1")[None], orders=(2, 3))
    assert abs(f[2][0, -1]) / np.abs(f[2]).max() > 0.1
    assert abs(f[3][0, -1]) / np.abs(f[3]).max() > 0.1


@pytest.mark.parametrize("tip", ["rigid", "cone-full"])
def test_lateral_tip_force_equals_lateral_sample_drive(multi75, tip):
    # a lateral apex force F along t is what a lateral sample displacement d2 = F/k2 applies through
    # the lateral spring (rigid tip), or through the cone's filter S (full cone): the two must agree
    c = ns.Contact(normal_stiffness=5e3, lateral_stiffness=2e3, tip_model=tip)
    f = [30e3, 400e3]
    a = ns.solve(multi75, c, ns.Drive(tip_lateral_force=1e-9), f, model="m4" if tip != "rigid" else "m3").z.values
    b = ns.solve(multi75, c, ns.Drive(sample_lateral=1e-9 / 2e3), f, model="m4" if tip != "rigid" else "m3").z.values
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a))


def test_s4_line_load_and_gap_written_out(multi75):
    """q(x) = −cos φ ε0 w/d(x)², d(x) = H cos φ + (x_c − x) sin φ (Eq. S4), written out here."""
    from nullspot.drive import electrostatic_line_load

    p = multi75
    eps0 = 8.8541878128e-12
    for x in (0.0, 0.5 * p.length, p.contact_position, p.length):
        d = p.tip_height * math.cos(p.tilt) + (p.length - p.tip_setback - x) * math.sin(p.tilt)
        assert p.gap(x) == pytest.approx(d, rel=1e-14)
        q = -math.cos(p.tilt) * eps0 * p.width / d**2
        assert electrostatic_line_load(p, x) == pytest.approx(q, rel=1e-14)
        assert electrostatic_line_load(p, x, width_ratio=0.3) == pytest.approx(0.3 * q, rel=1e-14)
    # beyond the contact the lever rises above the tip apex plane: the gap shrinks toward the free end
    assert p.gap(p.length) < p.gap(p.contact_position) < p.gap(0.0)
    np.testing.assert_allclose(p.gap(np.array([0.0, p.length])), [p.gap(0.0), p.gap(p.length)], rtol=1e-15)


def test_s18_series_stiffness_limits_and_its_use_by_the_solver(multi75):
    from nullspot.contact import complex_impedance, series_stiffness

    kc = 2e3
    assert series_stiffness(1e-3, kc) == pytest.approx(1e-3, rel=1e-6)  # soft contact: k2
    assert series_stiffness(1e12, kc) == pytest.approx(kc, rel=1e-8)  # stiff contact: saturates at k_cone
    assert series_stiffness(0.0, kc) == 0.0
    assert series_stiffness(5e3, math.inf) == 5e3
    k2c = complex_impedance(5e3, 1e-3, 2 * math.pi * 3e5)  # Eq. S3
    assert k2c == complex(5e3, 2 * math.pi * 3e5 * 1e-3)
    assert series_stiffness(k2c, kc) == pytest.approx(1 / (1 / k2c + 1 / kc), rel=1e-14)
    # the scalar-cone model is the rigid tip with k2 replaced by Eq. S18
    k1, k2 = 1e4, 8e3
    cone = ns.Contact(normal_stiffness=k1, lateral_stiffness=k2, normal_damping=0, tip_model="cone-scalar",
                      cone_lateral_stiffness=kc)
    rigid = ns.Contact(normal_stiffness=k1, lateral_stiffness=float(series_stiffness(k2, kc)), normal_damping=0)
    f = [30e3, 400e3]
    a = ns.solve(multi75, cone, ns.Drive.piezo(), f, model="m3").z.values
    b = ns.solve(multi75, rigid, ns.Drive.piezo(), f, model="m3").z.values
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a))
