"""The single operating-point call's shortcuts (issue #13): each checked against the longer route it replaces."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import nullspot as ns
from nullspot.minima import find_minima
from nullspot.resonance import complex_eigenfrequency, eigenfrequencies, resonances
from nullspot.solver import BeamModel


def test_refinement_from_the_four_sample_start_needs_one_evaluation():
    """The refinement starts at the minimum of the complex cubic through four samples (error ~h⁴), so
    the first exact evaluation finishes it: one call of the evaluator, and the minimum of |F| where
    d|F|²/dx = 2 Re(F̄ F′) vanishes, found independently by Brent's method, to 1e-12."""
    x0, k, w = 0.61803, 3.0, 5.0

    def derivs(x):  # F = e^{ikx} sin(w (x − x0)) + 1e-4 i and its first two derivatives (not a polynomial)
        e, s, c = np.exp(1j * k * x), np.sin(w * (x - x0)), np.cos(w * (x - x0))
        f = e * s + 1e-4j
        return np.stack([f, e * (1j * k * s + w * c), e * ((-k * k - w * w) * s + 2j * k * w * c)])

    calls = []

    def field(rows):
        def evaluate(x):
            calls.append(x.size)
            return derivs(x)
        return evaluate

    grid = np.linspace(0.0, 1.0, 601)
    m = find_minima(grid, derivs(grid)[0], (0.3, 0.9), field=field)

    def slope(x):
        f, df, _ = derivs(np.array([x]))
        return float(np.real(np.conj(f) * df)[0])

    exact = brentq(slope, x0 - 1e-3, x0 + 1e-3, xtol=1e-15, rtol=1e-15)
    assert str(m.kind) == "interior"
    assert abs(float(m.x) - exact) < 1e-12
    assert len(calls) == 1


@pytest.mark.parametrize("model,extra", [("m3", {}), ("m4", {}), ("m3", {"tip_model": "cone-scalar"})])
def test_determinant_damped_per_entry_is_each_determinant(model, extra):
    """``damped`` as a mask gives the damped determinant where True and the undamped one where False
    (one evaluation for both, as the resonance search uses it), for one contact and for a batch."""
    p = ns.preset("multi75e-g")
    c = ns.Contact(normal_stiffness=3e3, normal_damping=2e-6, **extra)
    omega = 2 * np.pi * np.linspace(1e5, 6e5, 7) * (1 + 0.003j)
    mask = np.array([True, False, True, True, False, False, True])
    ks = np.array([[3e2], [3e4]])
    for bm in (BeamModel(p, c, model), BeamModel(p, c, model, normal_stiffness=ks, lateral_stiffness=ks)):
        om = omega if bm._one_contact else np.broadcast_to(omega, (2, omega.size))
        mixed = bm.determinant(om, analytic=True, damped=mask)
        want = np.where(mask, bm.determinant(om, analytic=True), bm.determinant(om, analytic=True, damped=False))
        np.testing.assert_allclose(mixed, want, rtol=1e-12)


@pytest.mark.parametrize("k,air", [(1e2, 100.0), (1e4, 100.0), (1e6, 100.0), (3e3, 3e4), (3e3, 0.0)])
def test_resonance_roots_from_the_joint_iteration_are_the_separate_roots(k, air):
    """resonances finds the undamped and the damped eigenfrequency together (parabola steps from the
    chord root of the scan's bracket, both determinants in one evaluation per step): they equal the
    Chebyshev root of eigenfrequencies and the damped root iterated from it, to 1e-12 — also for a
    low Q and without air damping (both routes are good to ~1e-14 against Brent's method)."""
    p = ns.preset("multi75e-g").replace(air_damping=air)
    bm = BeamModel(p, ns.Contact(normal_stiffness=k, normal_damping=3e-6), "m4")
    r = resonances(bm)[0]
    f_u = eigenfrequencies(bm, 1)[:, 0]
    w = complex_eigenfrequency(bm, f_u)[0]
    assert abs(r.complex_frequency - w) <= 1e-12 * abs(w)
    assert r.undamped_frequency == pytest.approx(f_u[0], rel=1e-12)
