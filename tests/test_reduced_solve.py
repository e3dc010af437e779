"""The per-drive reduced solve (issue #13) against the full 4×4 system of ``BeamModel.assemble``.

``BeamModel.solution``/``pointwise`` eliminate the free-end rows by hand and solve the two contact
rows as a 2×2 system; ``assemble`` keeps the row-equilibrated 4×4 system solved by LAPACK (and
used for determinants). Both are reductions of the same equations (Eq. S10), so their states at
x_c agree to rounding times the clamped beam's e^{|α|L} cancellation: we allow
1e-11 + 1e-14·e^{|α|L} relative to the largest entry (≤ 5e-6 at |α|L = 20, ≤ 1e-10 below the
third contact mode), plus 1e-15 times the condition number of the 4×4 system near an eigenfrequency;
within the 1e-5 agreement with the independent references.
The closed-form Krylov functions are checked against their series (the pre-#13 basis) to 1e-12.
"""

import math

import numpy as np
import pytest

import nullspot as ns
from nullspot import _series as ser
from nullspot.drive import CHANNELS

ALL_CHANNELS = np.array([1e-12, 1e-12, 1e-10, 1e-10, 3.0, 1e-12])[: len(CHANNELS)]


def _four_by_four(bm, omega, amps):
    system = bm.assemble(omega)
    coef = system.solve() @ amps.T
    left = system.phi1 @ coef[..., 0:2, :] + system.p1 @ amps.T
    return coef, left


@pytest.mark.parametrize("model", ["m1", "m2", "m3", "m4"])
@pytest.mark.parametrize("tip_model", ["rigid", "cone-scalar", "cone-full"])
@pytest.mark.parametrize("k", [1.0, 1e4, 1e12])
def test_reduced_solve_matches_full_system(multi75, model, tip_model, k):
    c = ns.Contact(normal_stiffness=k, lateral_ratio=0.5, lateral_damping=1e-6, tip_model=tip_model)
    bm = ns.BeamModel(multi75, c, model)
    omega = 2 * np.pi * np.geomspace(50.0, 0.95 * bm.max_frequency(), 157)
    amps = ALL_CHANNELS[None, :]
    lam, _, c_red, left_red = bm._solve_drives(omega, amps)
    c_ref, left_ref = _four_by_four(bm, omega, amps)
    # both reductions lose ~ε·e^{|α|L} to the clamped beam's growing/decaying cancellation (the
    # pre-#13 doc's ~1e-8 at |α|L = 20; vs the 40-digit reference both are ~1e-9 there)
    # times the system's condition number near an eigenfrequency
    cond = np.linalg.cond(bm.assemble(omega).matrix)
    allow = 1e-11 + 1e-14 * np.exp(np.abs(lam) ** 0.25) + 1e-15 * cond
    for got, ref in ((left_red, left_ref), (c_red, c_ref)):
        err = np.abs(got - ref).max(axis=(-2, -1)) / np.abs(ref).max(axis=(-2, -1))
        assert np.all(err < allow), (model, tip_model, k, np.max(err / allow))


def test_overhang_resonance_falls_back_to_full_system(multi75):
    """A long overhang whose clamped mode (αΔ = 1.8751) lies in range: det G = 0 there."""
    p = multi75.replace(tip_setback=0.4 * multi75.length, air_damping=0.0)
    bm = ns.BeamModel(p, ns.Contact(normal_stiffness=100.0), "m3")
    alpha_l = 1.8751040687120917 / 0.4  # α L where the overhang's clamped–free mode sits
    w = math.sqrt(alpha_l**4 / bm.lam_scale)
    omega = w * (1 + np.linspace(-1e-3, 1e-3, 41))
    d = ser.krylov(bm.lam(omega), 0.4)
    det_g = np.abs(d[0] ** 2 - bm.lam(omega) * d[1] * d[3]) / np.abs(d[0]) ** 2
    assert det_g.min() < 1e-9  # the grid hits the singular point of the reduction
    amps = ALL_CHANNELS[None, :]
    _, _, c_red, left_red = bm._solve_drives(omega, amps)
    c_ref, left_ref = _four_by_four(bm, omega, amps)
    assert np.all(np.isfinite(c_red))
    err = np.abs(left_red - left_ref).max(axis=(-2, -1)) / np.abs(left_ref).max(axis=(-2, -1))
    assert np.all(err < 1e-8), err.max()


def test_krylov_closed_form_matches_series():
    lam = np.array([1e-8, 0.3 + 0.01j, 5.0, 100 - 3j, 2e4, 1.6e5 + 100j, -50 + 20j, 20.0**4])
    for x in (0.0, 1e-3, 0.05, 0.5, 0.93, 1.0):
        kv = ser.krylov(lam, x)
        n = ser.n_terms(float(np.max(np.abs(lam))) ** 0.25 * max(x, 1e-300))
        pw = ser.lambda_powers(lam, n)
        tab = ser.pad_table(ser.power_table(np.array([x]), 4 * n + 3))
        for i in range(4):
            for j in range(4):
                ref = pw @ ser.series_rows(tab, i, j, n)[:, 0]
                got = ser.krylov_derivative(kv, lam, i, j)
                scale = np.maximum(np.abs(ref), 1e-300)
                assert np.all(np.abs(got - ref) <= 1e-12 * scale + 1e-300), (x, i, j)


def test_few_and_many_positions_agree(multi75):
    """Closed-form evaluation (≤ CLOSED_FORM_POSITIONS positions) and the series (maps) agree."""
    from nullspot.solver import CLOSED_FORM_POSITIONS

    c = ns.Contact(normal_stiffness=1500.0)
    drive = ns.Drive.piezo() + ns.Drive.body_electrostatic(3.0, 1.0)
    f = np.linspace(1e3, 900e3, 301)
    x_many = np.linspace(0, multi75.length, CLOSED_FORM_POSITIONS + 5)
    for model in ("m1", "m2", "m3", "m4"):
        many = ns.solve(multi75, c, drive, f, x_many, model)
        for i in (0, 7, 13, 20):
            one = ns.solve(multi75, c, drive, f, x_many[i:i + 1], model)
            for name in ("z", "dz_dx", "d2z_dx2", "d3z_dx3"):
                ref = many[name].values[:, i]
                scale = np.abs(many[name].values).max(axis=1)
                assert np.all(np.abs(one[name].values[:, 0] - ref) <= 1e-10 * scale), (model, i, name)
