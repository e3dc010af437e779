"""The electrostatic load's moment tables are memoised per geometry (issue #13): a cached table is
the table, and no other probe, model or overhang width ever gets it."""

from __future__ import annotations

import numpy as np

import nullspot as ns
from nullspot import solver
from nullspot.contact import Contact
from nullspot.drive import unit_amplitudes


def _fields(probe, ratio=1.0):
    bm = solver.BeamModel(probe, Contact(normal_stiffness=2e3, lateral_ratio=1.0), "m3", ratio)
    omega = 2 * np.pi * np.linspace(300e3, 400e3, 7)
    x = np.linspace(0.0, 1.0, 40)  # > 16 positions: the general (map) path
    return bm.fields(omega, x, unit_amplitudes("electrostatic")[None, :])


def test_cached_tables_equal_fresh_ones_and_are_not_shared_across_geometries():
    a = ns.preset("multi75e-g")
    b = a.replace(tip_setback=a.tip_setback * 1.5)
    solver._MOMENTS.clear()
    fresh_a = _fields(a)
    assert len(solver._MOMENTS) > 0
    again_a = _fields(a)  # from the cache
    np.testing.assert_array_equal(np.asarray(again_a[0]), np.asarray(fresh_a[0]))
    fb = _fields(b)
    solver._MOMENTS.clear()
    np.testing.assert_array_equal(np.asarray(_fields(b)[0]), np.asarray(fb[0]))  # b never got a's tables
    assert not np.allclose(np.asarray(fb[0]), np.asarray(fresh_a[0]), rtol=1e-6, atol=0)
    solver._MOMENTS.clear()
    w = _fields(a, 0.5)
    solver._MOMENTS.clear()
    np.testing.assert_array_equal(np.asarray(_fields(a, 0.5)[0]), np.asarray(w[0]))
    assert all(not t.flags.writeable for t in solver._MOMENTS.values())


def test_cache_is_bounded():
    p = ns.preset("multi75e-g")
    solver._MOMENTS.clear()
    for i in range(solver._MOMENTS_MAX + 10):
        _fields(p.replace(length=p.length * (1 + 0.001 * i)))
    assert len(solver._MOMENTS) <= solver._MOMENTS_MAX


def _clear_plans():
    for cache in (solver._PLANS, solver._TABLES, solver._GEOMETRY, solver._MOMENTS, solver._POWERS):
        cache.clear()


def test_plans_shared_across_contacts_only_within_a_geometry():
    """The fused kernel's tables and contact constants are shared by contacts of one geometry (the
    springs and dashpots enter per call) and never by another tip, sample slope, cone, probe or
    model: results computed in one interleaved pass over such contacts equal each computed alone
    with every cache empty (bit for bit: a shared entry is the entry)."""
    p = ns.preset("multi75e-g")
    cases = [(p, Contact(normal_stiffness=k, lateral_ratio=0.5, **extra), model)
             for k in (3e2, 5e4)
             for extra in ({}, dict(tip_model="cone-scalar"), dict(tip_model="cone-full", cone_axial_stiffness=2e5),
                           dict(sample_slope=0.2), dict(normal_damping=0.0, lateral_damping=3e-6))
             for model in ("m3", "m4")]
    cases.append((p.replace(tip_height=p.tip_height * 0.8), Contact(normal_stiffness=5e4), "m3"))
    omega = 2 * np.pi * np.linspace(1e5, 6e5, 9)
    x = np.array([0.4, 0.9, 0.99])
    amps = np.stack([unit_amplitudes("d1"), unit_amplitudes("electrostatic")])
    _clear_plans()
    shared = []
    for probe, contact, model in cases:  # interleaved, caches filling up
        bm = solver.BeamModel(probe, contact, model)
        shared.append((bm.fields(omega, x, amps), bm.determinant(omega * (1 + 0.01j), analytic=True),
                       ns.operating_points(probe, contact, model).to_dict()))
    for (probe, contact, model), (fields, det, ops) in zip(cases, shared):
        _clear_plans()
        bm = solver.BeamModel(probe, contact, model)
        alone = bm.fields(omega, x, amps)
        assert all(np.array_equal(alone[j], fields[j]) for j in alone)
        assert np.array_equal(bm.determinant(omega * (1 + 0.01j), analytic=True), det)
        assert ns.operating_points(probe, contact, model).to_dict() == ops
