"""Self-checks of the independent reference solvers in ``tests/reference``.

Only the references are tested here (no ``nullspot`` import): against closed
forms derived by hand and against each other (FE vs collocation BVP).
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

try:  # works with `python -m pytest` and with tests/ as a package
    from tests.reference.beam_spec import BETA1_FREE, BETA1_PINNED, multi75_spec
    from tests.reference.bvp_reference import bvp_min_position, bvp_solve
    from tests.reference.hermite_fe import fe_eigenfrequency, fe_min_position, fe_solve
except ImportError:  # plain `pytest` (rootdir-relative import of tests/ dir)
    from reference.beam_spec import BETA1_FREE, BETA1_PINNED, multi75_spec
    from reference.bvp_reference import bvp_min_position, bvp_solve
    from reference.hermite_fe import fe_eigenfrequency, fe_min_position, fe_solve

TWO_PI = 2 * math.pi
BASE = multi75_spec()            # Multi75E-G-like, k1 = 1500 N/m, d1 = 3 pm


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.abs(a - b).max() / np.abs(b).max())


def f_of_beta(spec, beta_L):
    """f = (beta L)^2 / (2 pi L^2) sqrt(EI / mu)."""
    return beta_L**2 / (TWO_PI * spec.L**2) * math.sqrt(spec.EI / spec.mu)


def exact_root(fun, lo, hi):
    return brentq(fun, lo, hi, xtol=1e-15, rtol=1e-15)


BETA_FREE = exact_root(lambda b: 1 + math.cos(b) * math.cosh(b), 1.5, 2.5)
BETA_PIN = exact_root(lambda b: math.tan(b) - math.tanh(b), 3.5, 4.2)


def test_tabulated_roots():
    assert BETA_FREE == pytest.approx(BETA1_FREE, rel=1e-8)
    assert BETA_PIN == pytest.approx(BETA1_PINNED, rel=1e-8)


# ---------------------------------------------------------------- contact algebra
FULL_KW = dict(k1=1500.0, k2=420.0, c1=20e-6, c2=7e-6, d1=3e-12, d2=-1.3e-12 + 0.4e-12j,
               f0=2e-9, m_T=3e-13, psi=0.07)


@pytest.mark.parametrize("omega", [0.0, TWO_PI * 30e3, TWO_PI * 310e3])
def test_cone_route_with_zero_compliance_is_literal_S6_S9(omega):
    rigid = BASE.replace(**FULL_KW)
    cone = rigid.replace(cone="full")            # k_cone_lat = k_cone_ax = inf -> C_tip = 0
    assert np.allclose(cone.contact_matrix(omega), rigid.contact_matrix(omega), rtol=1e-13, atol=0)
    assert np.allclose(cone.contact_load(omega), rigid.contact_load(omega), rtol=1e-13, atol=0)
    # and, written out by hand: A^T Kc A - lam m_T diag(1,(H/4)^2) == EI[[U,X],[X,T]]
    s, c, H = math.sin(rigid.theta), math.cos(rigid.theta), rigid.H
    k1c, k2c = rigid.k1 + 1j * omega * rigid.c1, rigid.k2 + 1j * omega * rigid.c2
    n, t = np.array([-s, c]), np.array([c, s])
    Kc = k1c * np.outer(n, n) + k2c * np.outer(t, t)
    A = np.array([[0, H], [1, 0]])
    lam = omega**2 - 1j * rigid.g * omega
    K = A.T @ Kc @ A - lam * rigid.m_T * np.diag([1, (H / 4) ** 2])
    assert np.allclose(K, rigid.contact_matrix(omega), rtol=1e-13, atol=0)
    F = A.T @ (Kc @ (rigid.d1 * n + rigid.d2 * t) + rigid.f0 * n)
    R_M, R_F = rigid.moments(omega)
    assert np.allclose(F, rigid.EI * np.array([-R_F, R_M]), rtol=1e-13, atol=0)


def test_full_cone_equals_scalar_cone_at_theta0():
    sp = BASE.replace(**dict(FULL_KW, phi=0.0, psi=0.0), k_cone_lat=800.0)
    om = TWO_PI * 300e3
    full, scal = sp.replace(cone="full"), sp.replace(cone="scalar")
    assert np.allclose(full.contact_matrix(om), scal.contact_matrix(om), rtol=1e-13, atol=1e-18)
    assert np.allclose(full.contact_load(om), scal.contact_load(om), rtol=1e-13, atol=1e-24)


def test_cone_limits_and_symmetry():
    om = TWO_PI * 300e3
    sp = BASE.replace(**FULL_KW)
    stiff = sp.replace(cone="full", k_cone_lat=1e13, k_cone_ax=1e13)
    assert rel(stiff.contact_matrix(om), sp.contact_matrix(om)) < 1e-8
    soft = sp.replace(cone="full", k_cone_lat=300.0, k_cone_ax=2e3)
    K = soft.contact_matrix(om)
    assert abs(K[0, 1] - K[1, 0]) < 1e-13 * abs(K).max()
    # k2 = 0: Kc singular, the S Kc route must still work and the scalar cone is inert
    k20 = BASE.replace(cone="full", k_cone_lat=500.0)
    assert np.all(np.isfinite(k20.contact_matrix(om)))
    assert np.allclose(BASE.replace(cone="scalar", k_cone_lat=500.0).contact_matrix(om),
                       BASE.contact_matrix(om), rtol=1e-14, atol=0)


# ---------------------------------------------------------------- eigenfrequencies
@pytest.mark.parametrize("dx", [0.0, 10.9e-6])
def test_free_cantilever_eigenfrequency(dx):
    sp = BASE.replace(k1=0.0, c1=0.0, delta_x=dx)
    f = fe_eigenfrequency(sp, 1, n_elements=32)
    assert f == pytest.approx(75e3, rel=3e-9)          # m was built from the 9-digit beta1
    assert f == pytest.approx(f_of_beta(sp, BETA_FREE), rel=1e-10)


def test_spring_and_tip_mass_eigenfrequency_closed_form():
    """Clamped beam, end spring kappa = k1 L^3/EI, end mass ratio mt:
    1 + cos b cosh b - (kappa - mt b^4)/b^3 (cos b sinh b - sin b cosh b) = 0."""
    for k1, mt in [(1500.0, 0.0), (1500.0, 0.3), (40.0, 0.1)]:
        sp = BASE.replace(k1=k1, c1=0.0, g=0.0, H=1e-12, phi=0.0, delta_x=0.0, m_T=mt * BASE.m)
        kap = k1 * sp.L**3 / sp.EI
        ch = lambda b: (1 + math.cos(b) * math.cosh(b) - (kap - mt * b**4) / b**3
                        * (math.cos(b) * math.sinh(b) - math.sin(b) * math.cosh(b)))
        bs = np.linspace(0.3, 6.0, 3000)
        v = np.array([ch(b) for b in bs])
        i = int(np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0])
        beta = exact_root(ch, bs[i], bs[i + 1])
        assert fe_eigenfrequency(sp, 1, n_elements=32) == pytest.approx(f_of_beta(sp, beta), rel=1e-10)


def test_clamped_pinned_limit():
    """H -> 0, k2 = 0, k1 -> inf: beta L -> 3.92660231 (tan b = tanh b)."""
    def f_pin(kap):
        sp = BASE.replace(H=1e-15, k1=kap * BASE.EI / BASE.L**3, c1=0.0, g=0.0, delta_x=0.0)
        return fe_eigenfrequency(sp, 1, n_elements=32)
    f_ref = f_of_beta(BASE, BETA1_PINNED)
    assert f_pin(1e8) == pytest.approx(f_ref, rel=1e-6)
    # penalty error is ~C/kappa: extrapolate kappa -> inf
    assert 2 * f_pin(2e7) - f_pin(1e7) == pytest.approx(f_of_beta(BASE, BETA_PIN), rel=1e-9)


# ---------------------------------------------------------------- static closed forms
STATIC = BASE.replace(k1=0.0, c1=0.0, d1=0.0, g=0.0)


@pytest.mark.parametrize("omega", [0.0, TWO_PI * 1.0])
@pytest.mark.parametrize("dx", [0.0, 10.9e-6])
def test_static_tip_force(omega, dx):
    """Force P at x_c (theta = 0): z = P x^2 (3 x_c - x)/(6 EI), linear beyond x_c."""
    P = 1e-9
    sp = STATIC.replace(phi=0.0, f0=P, delta_x=dx)
    xc, EI = sp.x_c, sp.EI
    x = np.linspace(0, sp.L, 301)
    xi = np.minimum(x, xc)
    z = P * xi**2 * (3 * xc - xi) / (6 * EI) + (x - xi) * P * xc**2 / (2 * EI)
    dz = P * xi * (2 * xc - xi) / (2 * EI)
    if dx == 0:
        assert P * sp.L**3 / (3 * EI) == pytest.approx(z[-1], rel=1e-15)
    tol = 1e-10 if omega == 0 else 1e-8         # omega/omega_1 ~ 1e-5 -> 1e-10 dynamic shift
    for sol in (fe_solve(sp, omega), bvp_solve(sp, omega, tol=1e-8)):
        zz, dd = sol(x)
        assert rel(zz, z) < tol and rel(dd, dz) < tol


def test_static_tilted_force_moment_sign():
    """theta != 0, Delta x = 0, k = 0: normal force f0 n at the apex gives
    F = cos(theta) f0 and M = -H sin(theta) f0 at L: z(L) = F L^3/3EI + M L^2/2EI."""
    f0 = 1e-9
    sp = STATIC.replace(f0=f0, delta_x=0.0, psi=0.2)
    L, EI, th = sp.L, sp.EI, sp.theta
    F, M = math.cos(th) * f0, -sp.H * math.sin(th) * f0
    zL = F * L**3 / (3 * EI) + M * L**2 / (2 * EI)
    dzL = F * L**2 / (2 * EI) + M * L / EI
    for sol in (fe_solve(sp, 0.0), bvp_solve(sp, 0.0, tol=1e-8)):
        z, dz = sol(np.array([L]))
        assert z[0] == pytest.approx(zL, rel=1e-10) and dz[0] == pytest.approx(dzL, rel=1e-10)


@pytest.mark.parametrize("dx", [0.0, 10.9e-6])
def test_static_uniform_electrostatic_load(dx):
    """phi = 0 -> d = H, q uniform: z = q x^2 (6L^2 - 4Lx + x^2)/(24 EI)."""
    sp = STATIC.replace(phi=0.0, vac_dv=1.0, delta_x=dx)
    q = -8.8541878128e-12 * sp.w / sp.H**2
    assert float(sp.q(np.array([0.0]))[0]) == pytest.approx(q, rel=1e-14)
    L, EI = sp.L, sp.EI
    x = np.linspace(0, L, 301)
    z = q * x**2 * (6 * L**2 - 4 * L * x + x**2) / (24 * EI)
    dz = q * x * (3 * L**2 - 3 * L * x + x**2) / (6 * EI)
    for sol in (fe_solve(sp, 0.0), bvp_solve(sp, 0.0, tol=1e-8)):
        zz, dd = sol(x)
        assert rel(zz, z) < 1e-10 and rel(dd, dz) < 1e-10


def test_base_motion_rigid_translation():
    sp = STATIC.replace(u0=2e-11)
    for sol in (fe_solve(sp, 0.0), bvp_solve(sp, 0.0, tol=1e-8)):
        z, dz = sol(np.linspace(0, sp.L, 50))
        # exact in both formulations up to rounding: the FE solve's is 2-4e-13 here and depends on the
        # BLAS (thread count, CPU), so 1e-10 — still 1e5 below any modelling error
        assert np.allclose(z, 2e-11, rtol=1e-10, atol=0) and np.abs(dz).max() < 1e-10 * 2e-11 / sp.L


# ---------------------------------------------------------------- FE vs collocation
def _fe_vs_bvp(sp, f, tol=1e-8):
    om = TWO_PI * f
    x = np.linspace(0, sp.L, 517)
    zf, df = fe_solve(sp, om)(x)
    zb, db = bvp_solve(sp, om, tol=1e-8)(x)
    assert rel(zf, zb) < tol and rel(df, db) < tol


@pytest.mark.parametrize("vac_dv", [0.0, 1.0])
@pytest.mark.parametrize("f", [30e3, 300e3])
def test_fe_vs_bvp_multi75(f, vac_dv):
    _fe_vs_bvp(BASE.replace(vac_dv=vac_dv), f)


@pytest.mark.parametrize("kw", [
    dict(delta_x=0.0, vac_dv=1.0),
    dict(FULL_KW, u0=1e-11, vac_dv=1.0, w_oh_ratio=0.4),
    dict(FULL_KW, cone="full", k_cone_lat=800.0, k_cone_ax=5e3),
    dict(FULL_KW, cone="scalar", k_cone_lat=800.0),
    dict(k1=0.0, c1=0.0, d1=0.0, u0=1e-11),
], ids=["dx0", "all_terms", "cone_full", "cone_scalar", "free_base_drive"])
def test_fe_vs_bvp_variants(kw):
    _fe_vs_bvp(BASE.replace(**kw), 270e3)


def test_fe_richardson_self_convergence():
    sp, om = BASE.replace(vac_dv=1.0), TWO_PI * 330e3
    x = np.linspace(0, sp.L, 401)
    a, b = fe_solve(sp, om, 32)(x), fe_solve(sp, om, 64)(x)
    assert rel(a[0], b[0]) < 1e-9 and rel(a[1], b[1]) < 1e-9
    raw = fe_solve(sp, om, 64, richardson=False)(x)
    assert rel(raw[0], b[0]) > 10 * rel(a[0], b[0])      # extrapolation actually helps


@pytest.mark.parametrize("f,quantity", [(300e3, "dz"), (1.0e6, "z")])
def test_min_position_fe_vs_bvp(f, quantity):
    sp = BASE.replace(vac_dv=1.0)
    win = (20e-6, sp.x_c)
    xf = fe_min_position(sp, TWO_PI * f, win, quantity)
    xb = bvp_min_position(sp, TWO_PI * f, win, quantity, tol=1e-8)
    assert win[0] < xf < win[1]
    assert abs(xf - xb) < 1e-9 * sp.L
