"""The fused few-position kernel of ``BeamModel.fields`` (issue #13) against the general path.

``BeamModel.fields`` at ≤ FEW_POSITIONS shared positions for one contact takes every basis value
from λ-series tables and eliminates the contact and overhang rows on frequency-last stacks; the
general path (``BeamModel.solution(...).fields``: closed-form Krylov functions, the reduced solve
of ``_solve_drives``) is an independent evaluation of the same equations (Eq. S10). Both lose
~ε·e^{|α|L} to the clamped beam's growing/decaying cancellation and ε·cond near an
eigenfrequency, so they must agree to 1e-11 + 1e-14·e^{|α|L} + 1e-15·cond of the field scale
at each frequency (largest |d^j z/dx^j| over the lever; the tolerance of test_reduced_solve.py),
far inside the 1e-5 agreement with the independent references.
"""

import itertools
import math

import numpy as np
import pytest

import nullspot as ns
from nullspot import solver
from nullspot.drive import unit_amplitudes

ALL_CHANNELS = np.array([1e-12, 1e-12, 1e-10, 3.0, 1e-12, 1e-10])
X_BOTH = np.array([0.0, 0.3, 0.9, 0.97, 0.999, 1.0])  # both segments (x_c/L = 0.952 for Multi75E-G)


def _general(bm, omega, x, amps, orders=(0, 1, 2, 3)):
    return bm.solution(omega, amps).fields(x, orders)


def _check(bm, omega, x, amps, orders=(0, 1, 2, 3), grid=False):
    got = (bm.grid_fields if grid else bm.fields)(omega, x, amps, orders)
    ref = _general(bm, omega, x, amps, orders)
    # the field scale of each frequency: over the whole lever (one position may sit on a node)
    over = _general(bm, omega, np.linspace(0.0, 1.0, 41), amps, orders)
    cond = np.linalg.cond(bm.assemble(omega).matrix)
    allow = 1e-11 + 1e-14 * np.exp(np.abs(bm.lam(omega)) ** 0.25) + 1e-15 * cond
    for j in orders:
        assert got[j].shape == ref[j].shape == (omega.size, amps.shape[0], x.size)
        assert np.all(np.isfinite(got[j]))
        scale = np.abs(over[j]).max(axis=(1, 2))
        err = np.abs(got[j] - ref[j]).max(axis=(1, 2)) / scale
        assert np.all(err < allow), (j, float(np.max(err / allow)))
    return got


#: (model, tip model, k* in N/m): every model and tip from a soft to a 1e12 N/m contact.
CASES = list(itertools.product(solver.MODELS, ("rigid", "cone-scalar", "cone-full"), (1.0, 1e4, 1e12)))


@pytest.mark.parametrize(("model", "tip_model", "k"), CASES)
def test_few_kernel_matches_general_path(multi75, model, tip_model, k):
    contact = ns.Contact(tip_model=tip_model, normal_stiffness=k, lateral_ratio=0.5, lateral_damping=1e-6)
    bm = ns.BeamModel(multi75, contact, model)
    amps = np.stack([ALL_CHANNELS, unit_amplitudes("d1", 3e-12), unit_amplitudes("electrostatic", 3.0)])
    for omega in (2 * np.pi * np.geomspace(50.0, 0.95 * bm.max_frequency(), 157),):
        _check(bm, omega, X_BOTH, amps)
        _check(bm, omega, np.array([0.9]), amps[1:2], orders=(0, 1))


@pytest.mark.parametrize("change", [dict(tip_mass=2e-12), dict(tip_height=0.0), dict(air_damping=0.0)])
@pytest.mark.parametrize("model", ["m1", "m3", "m4"])
def test_few_kernel_other_probes(multi75, change, model):
    p = multi75.replace(**change)
    c = ns.Contact(normal_stiffness=3e3, lateral_ratio=0.5, sample_slope=0.1, normal_damping=0.0
                   if change.get("air_damping") == 0.0 else 20e-6)
    bm = ns.BeamModel(p, c, model)
    amps = ALL_CHANNELS.copy()
    if p.tip_height == 0.0:
        amps[3] = 0.0  # no gap: the body load is undefined (and refused)
    omega = 2 * np.pi * (np.linspace(1e3, 0.9 * bm.max_frequency(), 300) + 0.37)
    _check(bm, omega, X_BOTH, amps[None])


def test_few_kernel_blocks_calls_and_fallbacks(multi75):
    bm = ns.BeamModel(multi75, ns.Contact(normal_stiffness=1500.0), "m3")
    amps = ALL_CHANNELS[None]
    # a long axis is solved in blocks of _FEW_CHUNK with one workspace: same as one general solve
    omega = 2 * np.pi * np.linspace(1e3, 1e6, solver._FEW_CHUNK + 123)
    first = _check(bm, omega, np.array([0.5, 0.99]), amps)
    # results of a call are not overwritten by the next call (the workspace is internal)
    keep = {j: v.copy() for j, v in first.items()}
    bm.fields(omega[::-1].copy(), np.array([0.5, 0.99]), amps)
    assert all(np.array_equal(first[j], keep[j]) for j in keep)
    # positions that interleave the two segments take the general path (same numbers)
    x_mixed = np.array([0.5, 0.99, 0.6])
    got, ref = bm.fields(omega[:50], x_mixed, amps), _general(bm, omega[:50], x_mixed, amps)
    assert all(np.array_equal(got[j], ref[j]) for j in got)


def test_few_kernel_overhang_resonance(multi75):
    """A long overhang whose clamped mode (αΔ = 1.8751) is on the grid: the general path takes over."""
    p = multi75.replace(tip_setback=0.4 * multi75.length, air_damping=0.0)
    bm = ns.BeamModel(p, ns.Contact(normal_stiffness=100.0), "m3")
    amps = ALL_CHANNELS.copy()
    amps[3] = 0.0  # the long overhang touches the sample: no body load
    w = math.sqrt((1.8751040687120917 / 0.4) ** 4 / bm.lam_scale)
    omega = w * (1 + np.linspace(-1e-3, 1e-3, 41))
    got = bm.fields(omega, np.array([0.3, 0.8]), amps[None])
    ref = _general(bm, omega, np.array([0.3, 0.8]), amps[None])
    assert all(np.array_equal(got[j], ref[j]) for j in got)
    away = w * np.linspace(0.2, 0.6, 60)  # below it the kernel itself runs
    _check(bm, away, np.array([0.3, 0.8]), amps[None])


@pytest.mark.parametrize("model", ["m1", "m2", "m3", "m4"])
@pytest.mark.parametrize("tip_model", ["rigid", "cone-scalar", "cone-full"])
def test_few_kernel_contact_batches(multi75, model, tip_model):
    """Batches of contacts (k* from 1 to 1e12 N/m), on a (contact, frequency) grid and entry by entry."""
    ks = np.geomspace(1.0, 1e12, 13)
    c = ns.Contact.isotropic(1e4, tip_model=tip_model)
    bm = ns.BeamModel(multi75, c, model, normal_stiffness=ks, lateral_stiffness=0.5 * ks,
                      normal_damping=np.linspace(0.0, 1e-4, ks.size))
    amps = np.stack([ALL_CHANNELS, unit_amplitudes("d1", 3e-12)])
    f_max = 0.9 * bm.max_frequency()
    for omega in (2 * np.pi * np.geomspace(50.0, f_max, 29)[None, :], 2 * np.pi * np.geomspace(1e3, f_max, ks.size)):
        got = bm.fields(omega, X_BOTH, amps)
        ref = _general(bm, omega, X_BOTH, amps)
        lam = np.broadcast_to(bm.lam(omega), got[0].shape[:-2])
        cond = np.linalg.cond(bm.assemble(omega).matrix)
        allow = 1e-11 + 1e-14 * np.exp(np.abs(lam) ** 0.25) + 1e-15 * cond
        over = _general(bm, omega, np.linspace(0.0, 1.0, 41), amps)  # field scale over the lever
        for j in got:
            assert got[j].shape == ref[j].shape == lam.shape + (2, X_BOTH.size)
            err = np.abs(got[j] - ref[j]).max(axis=(-2, -1)) / np.abs(over[j]).max(axis=(-2, -1))
            assert np.all(err < allow), (j, float(np.max(err / allow)))


@pytest.mark.parametrize(("model", "tip_model"), list(itertools.product(solver.MODELS, ("rigid", "cone-scalar",
                                                                                            "cone-full"))))
def test_few_kernel_wide_mode(multi75, model, tip_model):
    """BeamModel.grid_fields (many positions at ≤ GRID_FREQUENCIES frequencies: an operating-point grid)
    takes the kernel's wide mode — one product of the positions' table with coefficients × λ^k — and
    agrees with the general path."""
    contact = ns.Contact(tip_model=tip_model, normal_stiffness=2e3, lateral_ratio=0.5, lateral_damping=1e-6)
    bm = ns.BeamModel(multi75, contact, model)
    grid = np.unique(np.concatenate([np.linspace(0.0, 1.0, 601), [bm.layout.contact]]))
    amps = np.stack([ALL_CHANNELS, unit_amplitudes("d1", 3e-12), unit_amplitudes("electrostatic", 3.0)])
    for omega in (2 * np.pi * np.array([2.5e5, 3e4]), 2 * np.pi * np.geomspace(1e3, 0.9 * bm.max_frequency(), 4)):
        _check(bm, omega, grid, amps, grid=True)
        assert any(key[4] == grid.tobytes() for key in solver._TABLES)
    with pytest.raises(ns.ParameterError, match="grid_fields takes one contact"):
        bm.grid_fields(2 * np.pi * np.linspace(1e4, 1e5, 5), grid, amps)


@pytest.mark.parametrize(("model", "tip_model"), list(itertools.product(solver.MODELS, ("rigid", "cone-scalar",
                                                                                            "cone-full"))))
def test_determinant_matches_the_assembled_system(multi75, model, tip_model):
    """BeamModel.determinant (Laplace expansion of the 4×4 system from its blocks) against LAPACK's
    determinant of the assembled, row-equilibrated system: real and complex ω, analytic and scaled,
    one contact and a batch, and the undamped system. Both are rounding-level evaluations of one
    determinant: they agree to 1e-12 of the product of the system's row maxima (measured ≤ 3e-14)."""
    for k in (1.0, 1e4, 1e12):
        contact = ns.Contact(tip_model=tip_model, normal_stiffness=k, lateral_ratio=0.5, lateral_damping=1e-6)
        bm = ns.BeamModel(multi75, contact, model)
        f = np.geomspace(1e3, 0.99 * bm.max_frequency(), 97)
        for omega in (2 * np.pi * f, 2 * np.pi * f * (1 + 0.02j)):
            system = bm.assemble(omega)
            ref = np.linalg.det(system.matrix)
            assert np.all(np.abs(bm.determinant(omega) - ref) < 1e-12)
            assert np.all(np.abs(bm.determinant(omega, analytic=True) / system.row_scale - ref) < 1e-12)
        undamped = bm.undamped().assemble(2 * np.pi * f)
        assert np.all(np.abs(bm._determinant(2 * np.pi * f, damped=False) - np.linalg.det(undamped.matrix)) < 1e-12)
    ks = np.geomspace(1.0, 1e12, 7)
    batch = ns.BeamModel(multi75, ns.Contact.isotropic(1e4, tip_model=tip_model), model, normal_stiffness=ks,
                         lateral_stiffness=0.5 * ks, normal_damping=np.linspace(0.0, 1e-4, ks.size))
    omega = 2 * np.pi * np.geomspace(1e3, 1e6, 31)[None, :] * np.ones((ks.size, 1))
    system = batch.assemble(omega)
    got = batch.determinant(omega, analytic=True)
    assert got.shape == omega.shape
    assert np.all(np.abs(got / system.row_scale - np.linalg.det(system.matrix)) < 1e-12)


@pytest.mark.parametrize("model", solver.MODELS)
def test_local_fields_carry_the_exact_state(multi75, model):
    """BeamModel.local_fields (the initial-value solution of Eq. S1 from z..z‴ at a grid sample across
    ≤ one grid step) against the general path at the same positions: agreement to 1e-11 of each
    derivative's scale over the lever (rounding, plus the general path's ε·e^{|α|L} at 1 MHz)."""
    bm = ns.BeamModel(multi75, ns.Contact.isotropic(1e4), model)
    xc = bm.layout.contact
    grid = np.unique(np.concatenate([np.linspace(0.0, 1.0, 601), [xc]]))
    rng = np.random.default_rng(7)
    for f, amps in ((2.5e5, unit_amplitudes("d1")), (3e4, unit_amplitudes("electrostatic")),
                    (1e6, unit_amplitudes("d1") + unit_amplitudes("electrostatic", 2.0))):
        omega = 2 * np.pi * f
        g = bm.fields(np.array([omega]), grid, amps[None], (0, 1, 2, 3))
        state = np.stack([g[j][0, 0] for j in range(4)])
        i = rng.integers(1, grid.size - 1, 300)
        x0 = grid[i]
        x = x0 + rng.uniform(-1.0, 1.0, i.size) / 600
        seg2 = x0 > xc * (1 + 1e-15)
        x = np.where(seg2, np.clip(x, xc * (1 + 1e-14), 1.0), np.clip(x, 0.0, xc))  # stay on the anchor's segment
        got = bm.local_fields(np.full(i.size, omega), np.full(i.size, amps[3]), x0, state[:, i], x)
        ref = bm.solution(np.array([omega]), amps[None]).fields(x, (0, 1, 2, 3))
        for j in range(4):
            err = np.max(np.abs(got[j] - ref[j][0, 0])) / np.max(np.abs(state[j]))
            assert err < 1e-11, (f, j, err)


@pytest.mark.parametrize("model", ["m1", "m2", "m3", "m4"])
def test_operating_points_grid_independent(multi75, model):
    """The one-contact search (grid from BeamModel.grid_fields, refinement by local_fields) and a
    finer grid (> GRID_POSITIONS: the map path) find the same minima: each is refined with the exact
    field, so the positions agree far below the grid step (1e-9 of L; measured ≲ 1e-15)."""
    bm = ns.BeamModel(multi75, ns.Contact.isotropic(1e4), model)
    coarse = ns.operating_points_batch(bm)[0]
    fine = ns.operating_points_batch(bm, grid_points=2 * solver.GRID_POSITIONS)[0]
    for key in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
        a, b = getattr(coarse, key), getattr(fine, key)
        assert a.kind == b.kind
        if a.kind == "interior":
            assert abs(a.x_over_l - b.x_over_l) < 1e-9, (key, a, b)
