"""Closed-form eigenfrequency limits (issue #2). Each characteristic equation is derived here from
the beam equation with explicit cosh/sinh/cos/sin, independent of the solver's series basis."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import nullspot as ns

from .conftest import first_root

HUGE = 1e12  # N/m; the finite-stiffness correction is ~ (EI/L³)/k ≈ 1e-12, far below the tolerances


def freq_from_beta_l(probe, beta_l):
    """f for a lever eigenvalue βL: ω = (βL)² sqrt(EI/(m L³))."""
    return beta_l**2 * math.sqrt(probe.flexural_rigidity / (probe.lever_mass * probe.length**3)) / (2 * math.pi)


def test_free_lever_is_f_free(multi75_undamped):
    bm = ns.BeamModel(multi75_undamped, ns.Contact(normal_stiffness=0, normal_damping=0), "m3")
    f = first_root(bm, 40e3, 120e3)
    # f_free defines the mass, so the first free root must return it to rounding (1e-10)
    assert f == pytest.approx(75e3, rel=1e-10)


def test_clamped_pinned(multi75_undamped):
    # untilted, H -> 0, k2 = 0, k1 -> inf at the end (m1): clamped-pinned, tan(βL) = tanh(βL)
    beta = brentq(lambda b: math.tan(b) - math.tanh(b), 3.5, 4.5)
    assert beta == pytest.approx(3.9266, abs=1e-4)
    p = multi75_undamped.replace(tip_height=1e-15, tilt=0.0)
    bm = ns.BeamModel(p, ns.Contact(normal_stiffness=HUGE, normal_damping=0), "m1")
    f = first_root(bm, 200e3, 450e3)
    assert f == pytest.approx(freq_from_beta_l(p, beta), rel=1e-9)


def test_tilted_pin_m1(multi75_undamped):
    # k1 -> inf, k2 = 0, tilted tip at the end: z = a z', z'' = a z''' at L, a = H tan θ
    p = multi75_undamped
    a = p.tip_height * math.tan(p.tilt) / p.length  # in units of L

    def char(b):
        ch, sh, c, s = math.cosh(b), math.sinh(b), math.cos(b), math.sin(b)
        # z = A(cosh - cos) + B(sinh - sin); derivatives in units of L (x = 1)
        z = (ch - c, sh - s)
        z1 = (b * (sh + s), b * (ch - c))
        z2 = (b * b * (ch + c), b * b * (sh + s))
        z3 = (b**3 * (sh - s), b**3 * (ch + c))
        r1 = (z[0] - a * z1[0], z[1] - a * z1[1])
        r2 = (z2[0] - a * z3[0], z2[1] - a * z3[1])
        return r1[0] * r2[1] - r1[1] * r2[0]

    beta = brentq(char, 3.6, 4.3)
    f_expected = freq_from_beta_l(p, beta)
    bm = ns.BeamModel(p, ns.Contact(normal_stiffness=HUGE, normal_damping=0), "m1")
    f = first_root(bm, 250e3, 450e3)
    assert f == pytest.approx(f_expected, rel=1e-9)
    # the paper's numbers: 336 kHz, +2.1 % over clamped-pinned (Table S3, M1 row)
    f_cp = freq_from_beta_l(p, brentq(lambda b: math.tan(b) - math.tanh(b), 3.5, 4.5))
    assert f == pytest.approx(336e3, rel=2e-3)
    assert (f / f_cp - 1) * 100 == pytest.approx(2.1, abs=0.05)


def test_m3_rigid_stiff_is_clamped_clamped(multi75_undamped):
    # k1 = k2 -> inf, rigid tip: z(x_c) = z'(x_c) = 0; first mode is clamped-clamped on [0, x_c]
    p = multi75_undamped
    beta = brentq(lambda b: math.cos(b) * math.cosh(b) - 1.0, 4.0, 5.0)
    xc = p.contact_position / p.length
    bm = ns.BeamModel(p, ns.Contact.isotropic(HUGE, normal_damping=0), "m3")
    f = first_root(bm, 300e3, 700e3)
    assert f == pytest.approx(freq_from_beta_l(p, beta / xc), rel=1e-8)


def test_m4_full_cone_stiff_is_pinned_with_rotational_spring(multi75_undamped):
    # k -> inf through a laterally compliant, axially rigid cone: pinned at x_c with a rotational
    # spring k_r = k_cone H²; the overhang stays a free segment attached through slope continuity.
    p = multi75_undamped
    kcone = 2e3
    L, ei = p.length, p.flexural_rigidity
    xc, dx = p.contact_position / L, p.tip_setback / L
    kr = kcone * p.tip_height**2 * L / ei  # scaled rotational stiffness

    def char(b):
        def seg1(x):  # clamped basis (cosh - cos, sinh - sin) and derivatives, x in units of L
            ch, sh, c, s = math.cosh(b * x), math.sinh(b * x), math.cos(b * x), math.sin(b * x)
            return np.array([[ch - c, sh - s], [b * (sh + s), b * (ch - c)], [b * b * (ch + c), b * b * (sh + s)]])

        def seg2(xi):  # (cosh, sinh, cos, sin)(b ξ) and derivatives up to 3
            ch, sh, c, s = math.cosh(b * xi), math.sinh(b * xi), math.cos(b * xi), math.sin(b * xi)
            return np.array([[ch, sh, c, s], [b * sh, b * ch, -b * s, b * c],
                             [b * b * ch, b * b * sh, -b * b * c, -b * b * s],
                             [b**3 * sh, b**3 * ch, b**3 * s, -b**3 * c]])

        s1, s20, s2e = seg1(xc), seg2(0.0), seg2(dx)
        m = np.zeros((6, 6))
        m[0, 0:2] = s1[0]  # z1(x_c) = 0
        m[1, 2:6] = s20[0]  # z2(0) = 0
        m[2, 0:2], m[2, 2:6] = s1[1], -s20[1]  # slope continuity
        m[3, 0:2], m[3, 2:6] = s1[2] + kr * s1[1], -s20[2]  # z1'' - z2'' + k_r z' = 0
        m[4, 2:6] = s2e[2]  # free end
        m[5, 2:6] = s2e[3]
        return np.linalg.det(m)

    bs = np.linspace(3.0, 5.5, 400)
    vals = [char(b) for b in bs]
    i = next(k for k in range(len(bs) - 1) if np.sign(vals[k]) != np.sign(vals[k + 1]))
    beta = brentq(char, bs[i], bs[i + 1], xtol=1e-14)
    contact = ns.Contact.isotropic(HUGE, normal_damping=0, tip_model="cone-full", cone_lateral_stiffness=kcone)
    bm = ns.BeamModel(p, contact, "m4")
    f = first_root(bm, 300e3, 600e3)
    assert f == pytest.approx(freq_from_beta_l(p, beta), rel=1e-8)


def test_higher_modes_free_lever(multi75_undamped):
    # free cantilever: β_n L = 1.8751, 4.6941, 7.8548 (roots of 1 + cos cosh = 0)
    betas = [brentq(lambda b: 1 + math.cos(b) * math.cosh(b), a, b) for a, b in ((1, 3), (4, 5.5), (7, 8.5))]
    bm = ns.BeamModel(multi75_undamped, ns.Contact(normal_stiffness=0, normal_damping=0), "m3")
    f = ns.eigenfrequencies(bm, 3)[0]
    for fn, b in zip(f, betas):
        assert fn == pytest.approx(freq_from_beta_l(multi75_undamped, b), rel=1e-9)


def test_second_contact_mode_peak(multi75):
    c = ns.Contact(normal_stiffness=1e4)
    r2 = ns.contact_resonance(multi75, c, "m3", mode=2, x_over_l=0.3)
    bm = ns.BeamModel(multi75, c, "m3")
    f_u = ns.eigenfrequencies(bm, 2)[0]
    assert r2.undamped_frequency == pytest.approx(f_u[1], rel=1e-12)
    # a weakly damped mode: the damped peak sits within a line width of the eigenfrequency
    assert abs(r2.frequency - r2.undamped_frequency) < r2.frequency / r2.q_factor
