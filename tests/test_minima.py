"""The one null search (nullspot.minima / nullspot.nulls) on fields with known minima."""

from __future__ import annotations

import math

from pathlib import Path

import numpy as np
import pytest

import nullspot as ns
from nullspot.minima import find_minima
from nullspot.nulls import NullPoint, OperatingPoints, find_null, rebound, separation_um

X = np.linspace(0.0, 1.0, 201)  # sample spacing 0.005


def linear(x0, offset):
    """F(x) = (x − x0) + i·offset: |F| has its minimum |offset| at x0 and |F|² is exactly quadratic."""
    def f(x):
        return (np.asarray(x) - x0) + 1j * offset

    def fields(rows):
        return lambda x: np.stack([f(x), np.ones(np.shape(x), complex), np.zeros(np.shape(x), complex)])

    return f, fields


@pytest.mark.parametrize("mode", ["samples", "values", "derivatives"])
def test_interior_minimum_of_a_linear_field(mode):
    f, fields = linear(0.3712, 1e-3)
    field = {"samples": None, "values": lambda rows: (lambda x: f(x)[None]), "derivatives": fields}[mode]
    m = find_minima(X, f(X), (0.05, 0.9), field=field)
    # parabola on |F|² and Newton are exact for a linear F; golden section converges to ~1e-8 of the bracket
    tol = 1e-9 if mode == "values" else 1e-12
    assert str(m.kind) == "interior"
    assert m.x == pytest.approx(0.3712, abs=tol)
    assert m.value == pytest.approx(1e-3, rel=1e-6)
    assert m.depth == pytest.approx(1e-3 / np.abs(f(X)).max(), rel=1e-6)


def test_boundary_minimum_and_none():
    f = X + 0.5
    m = find_minima(X, f, (0.2, 0.8))
    assert str(m.kind) == "boundary" and m.x == pytest.approx(0.2) and m.value == pytest.approx(0.7)
    z = find_minima(X, np.zeros_like(X), (0.2, 0.8))
    assert str(z.kind) == "none" and math.isnan(z.x) and math.isnan(z.depth)
    bad = find_minima(X, np.where(X > 0.5, np.nan, X), (0.2, 0.8))
    assert str(bad.kind) == "none"
    empty = find_minima(X, X + 1.0, (0.2001, 0.2002))  # no sample inside the window
    assert str(empty.kind) == "none"


@pytest.mark.parametrize("mode", ["samples", "derivatives"])
def test_minimum_inside_the_first_window_interval_is_interior(mode):
    # the window starts on a sample and the true minimum lies 0.0015 inside it: the samples show an
    # edge minimum, the slope of |F|² at the edge points inward
    f, fields = linear(0.2015, 1e-4)
    m = find_minima(X, f(X), (0.2, 0.8), field=None if mode == "samples" else fields)
    assert str(m.kind) == "interior" and m.x == pytest.approx(0.2015, abs=1e-12)


def test_kink_is_never_an_interior_minimum():
    v = np.abs(X - 0.5) + 0.1  # a V-shaped |F| with its kink on a sample
    assert str(find_minima(X, v, (0.05, 0.9)).kind) == "interior"
    m = find_minima(X, v, (0.05, 0.9), kink=0.5)
    assert str(m.kind) == "boundary"


@pytest.mark.parametrize("mode", ["samples", "derivatives"])
def test_exterior_extrapolation_beyond_the_free_end(mode):
    f, fields = linear(1.03, 2e-3)
    field = None if mode == "samples" else fields
    m = find_minima(X, f(X), (0.8, 1.0), field=field, extrapolate=0.05)
    assert str(m.kind) == "exterior"
    # exact for a linear F up to rounding of |F|² (extrapolated 6 sample steps out)
    assert m.x == pytest.approx(1.03, abs=1e-9) and m.value == pytest.approx(2e-3, rel=1e-6)
    # too far for the allowed extrapolation, or extrapolation off: a boundary minimum at the end
    for extra in (0.02, 0.0):
        b = find_minima(X, f(X), (0.8, 1.0), field=field, extrapolate=extra)
        assert str(b.kind) == "boundary" and b.x == 1.0
    # a real signed field crossing zero beyond the end: |F|min = 0 is recovered up to the square
    # root of the rounding error of |F|² (~1e-16 of max|F|², so ~1e-8 of max|F|)
    r = find_minima(X, 1.04 - X, (0.8, 1.0), extrapolate=0.1)
    assert str(r.kind) == "exterior" and r.x == pytest.approx(1.04, abs=1e-9) and r.value < 1e-6
    p = NullPoint.at(r.x, r.depth, r.kind, 225e-6)
    assert p.from_end_um == pytest.approx(-0.04 * 225, rel=1e-9)


def test_exterior_only_beyond_the_sampled_range():
    f, _ = linear(0.93, 1e-3)  # minimum beyond the window edge but inside the samples
    m = find_minima(X, f(X), (0.5, 0.9), extrapolate=0.5)
    assert str(m.kind) == "boundary" and m.x == pytest.approx(0.9)


def test_rows_are_independent():
    x0s = [0.31, 0.52, 0.77]
    vals = np.stack([linear(x0, 1e-3)[0](X) for x0 in x0s] + [X + 1.0])
    m = find_minima(X, vals, (0.05, 0.9))
    assert list(m.kind) == ["interior"] * 3 + ["boundary"]
    np.testing.assert_allclose(m.x[:3], x0s, atol=1e-12)
    for i, row in enumerate(vals):
        one = find_minima(X, row, (0.05, 0.9))
        assert one.x == m.x[i] and str(one.kind) == m.kind[i]


def test_bad_input_is_a_parameter_error():
    with pytest.raises(ns.ParameterError, match="shape"):
        find_minima(X, np.ones(10))
    with pytest.raises(ns.ParameterError, match="increasing"):
        find_minima(X[::-1], np.ones(X.size))
    with pytest.raises(ns.ParameterError, match="extrapolate"):
        find_minima(X, np.ones(X.size), extrapolate=-1)


def test_sampled_beam_field_reproduces_the_refined_operating_points(multi75):
    """A model that only samples z on a grid (as the 3-D model does) finds the beam's D-NS/D-ESBS.

    The parabola through |z|² on a 1200-interval grid is accurate to far below the grid step; the
    beam's own points are refined with the closed-form derivatives.
    """
    contact = ns.Contact.isotropic(1e4, tip_model="cone-full")
    ops = ns.operating_points(multi75, contact, "m4")
    x = np.linspace(0, multi75.length, 1201)
    xl = x / multi75.length
    zr = ns.solve(multi75, contact, ns.Drive.piezo(), [ops.resonance.frequency], x, "m4", orders=(0,)).z.values[0]
    zq = ns.solve(multi75, contact, ns.Drive.body_electrostatic(), [30e3], x, "m4", orders=(0,)).z.values[0]
    d_ns = find_null(xl, zr, (0.8, 1.0), multi75.length)
    d_esbs = find_null(xl, zq, (0.8, 1.0), multi75.length)
    assert d_ns.kind == d_esbs.kind == "interior"
    assert d_ns.x_over_l == pytest.approx(ops.d_ns.x_over_l, abs=1e-5)
    assert d_esbs.x_over_l == pytest.approx(ops.d_esbs.x_over_l, abs=1e-5)
    assert rebound(zr) == pytest.approx(ops.rebound, rel=1e-3)
    # an exact evaluator (here the beam itself) removes the grid error
    bm = ns.BeamModel(multi75, contact, "m4")
    om = 2 * np.pi * ops.resonance.frequency
    ev = lambda xx: bm.point_fields(np.full(np.shape(xx), om), xx, ns.Drive.piezo().amplitudes())[0]  # noqa: E731
    exact = find_null(xl, zr, (0.8, 1.0), multi75.length, ev)
    assert exact.x_over_l == pytest.approx(ops.d_ns.x_over_l, abs=1e-8)


def test_operating_points_for_a_non_beam_model():
    res = ns.Resonance(400e3, 401e3, 120.0, complex(401e3, 1.7e3))
    d_ns = NullPoint.at(0.96, 1e-3, "interior", 240e-6)
    d_esbs = NullPoint.at(0.97, 2e-3, "interior", 240e-6)
    s = NullPoint.at(0.5, 1e-4, "interior", 240e-6)
    o = OperatingPoints(model="fem3d", tip_model="3-d cone", resonance=res, contact_x_over_l=0.955, rebound=0.17,
                        d_ns=d_ns, s_ns=s, d_esbs=d_esbs, s_esbs=s, quasistatic_hz=30e3,
                        info={"n_dofs": 1234, "field_model": "3d"})
    assert o.separation_um == pytest.approx(0.01 * 240, rel=1e-9)
    d = o.to_dict()
    assert d["model"] == "fem3d" and d["n_dofs"] == 1234 and d["separation_um"] == pytest.approx(2.4)
    assert set(d["d_ns"]) == {"x_over_l", "from_end_um", "depth", "kind"}


def test_separation_helper_is_elementwise():
    dns = np.array([10.0, 10.0, 10.0])
    des = np.array([8.0, 8.0, 8.0])
    sep = separation_um(dns, np.array(["interior", "boundary", "interior"]), des,
                        np.array(["interior", "interior", "none"]))
    np.testing.assert_array_equal(np.isnan(sep), [False, True, True])
    assert sep[0] == 2.0
    assert separation_um(10.0, "interior", 8.5, "interior") == 1.5
    assert math.isnan(separation_um(10.0, "interior", math.nan, "none"))


def test_fem3d_uses_the_core_null_search():
    """One home for the null search (issue #14): fem3d's operating points come from nulls.find_null,
    not a copy (the drop-in comparison this replaced always skipped once fem3d adopted it)."""
    import nullspot.fem3d.observables as obs

    assert getattr(obs, "find_null", find_null) is find_null
    src = Path(obs.__file__).read_text()
    assert "def find_null" not in src


