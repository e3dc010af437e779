"""Closed form vs the independent Hermite FE beam and scipy solve_bvp (tests/reference/), which
share no code with the solver: same physics (Eqs. S1–S17), different discretisation."""

import math

import numpy as np
import pytest

import nullspot as ns
from nullspot.nulls import ES_UNIT
from nullspot.resonance import PIEZO_UNIT

from .reference.beam_spec import BeamSpec
from .reference.bvp_reference import bvp_solve
from .reference.hermite_fe import fe_min_position, fe_solve


def spec_for(probe, contact, drive, model):
    cone = {"rigid": None, "cone-scalar": "scalar", "cone-full": "full"}[ns.solver.effective_tip_model(model, contact)]
    return BeamSpec(
        L=probe.length, EI=probe.flexural_rigidity, m=probe.lever_mass, g=probe.air_damping,
        delta_x=0.0 if model == "m1" else probe.tip_setback, H=probe.tip_height, phi=probe.tilt,
        psi=contact.sample_slope, m_T=probe.tip_mass, k1=contact.normal_stiffness, k2=contact.k2,
        c1=contact.normal_damping, c2=contact.lateral_damping, d1=drive.sample_normal,
        d2=drive.sample_lateral, f0=drive.tip_force, u0=drive.base_displacement, w=probe.width,
        w_oh_ratio=drive.overhang_width_ratio, eps_r=drive.relative_permittivity,
        vac_dv=drive.ac_voltage * drive.potential_difference, cone=cone,
        k_cone_lat=contact.cone_lateral_stiffness, k_cone_ax=contact.cone_axial_stiffness,
    )


CASES = [
    ("m3", ns.Contact(normal_stiffness=1500.0)),
    ("m3", ns.Contact(normal_stiffness=7.1e3, lateral_ratio=0.85, lateral_damping=1e-6, sample_slope=0.05)),
    ("m4", ns.Contact.isotropic(1e4)),
    ("m4", ns.Contact.isotropic(1e5, tip_model="cone-scalar")),
    ("m4", ns.Contact.isotropic(3e3, tip_model="cone-full", cone_axial_stiffness=5e4)),
    ("m1", ns.Contact(normal_stiffness=1500.0, lateral_ratio=0.4)),
]
DRIVE = ns.Drive(sample_normal=3e-12, sample_lateral=1e-12, tip_force=1e-10, ac_voltage=3.0,
                 potential_difference=1.0, overhang_width_ratio=0.6, base_displacement=2e-12)


@pytest.mark.parametrize("model,contact", CASES)
@pytest.mark.parametrize("freq", [30e3, 350e3, 1.2e6])
def test_fields_match_fe(multi75, model, contact, freq):
    probe = multi75.replace(tip_mass=2e-12)
    x = np.linspace(0, probe.length, 301)
    ds = ns.solve(probe, contact, DRIVE, [freq], x, model, orders=(0, 1))
    fe = fe_solve(spec_for(probe, contact, DRIVE, model), 2 * math.pi * freq, n_elements=64)
    z_fe, dz_fe = fe.eval(x)
    z, dz = ds.z.values[0], ds.dz_dx.values[0]
    # FE with Richardson extrapolation is good to ~1e-11 of the field scale; 1e-8 leaves margin
    assert np.max(np.abs(z - z_fe)) <= 1e-8 * np.max(np.abs(z_fe))
    assert np.max(np.abs(dz - dz_fe)) <= 1e-8 * np.max(np.abs(dz_fe))


@pytest.mark.parametrize("with_load", [False, True])
def test_fields_match_solve_bvp(multi75, with_load):
    contact = ns.Contact(normal_stiffness=1500.0)
    drive = ns.Drive.piezo() + (ns.Drive.body_electrostatic(3.0, 1.0) if with_load else ns.Drive())
    x = np.linspace(0, multi75.length, 201)
    for freq in (30e3, 366.8e3):
        ds = ns.solve(multi75, contact, drive, [freq], x, "m3", orders=(0, 1))
        sol = bvp_solve(spec_for(multi75, contact, drive, "m3"), 2 * math.pi * freq, tol=1e-8)
        z_b, dz_b = sol(x)
        # the issue asks for 1 %; solve_bvp at tol 1e-8 agrees far better, so we hold it to 1e-6
        assert np.max(np.abs(ds.z.values[0] - z_b)) <= 1e-6 * np.max(np.abs(z_b))
        assert np.max(np.abs(ds.dz_dx.values[0] - dz_b)) <= 1e-6 * np.max(np.abs(dz_b))


@pytest.mark.parametrize("model,contact", [
    ("m3", ns.Contact(normal_stiffness=1500.0)),
    ("m3", ns.Contact(normal_stiffness=7.1e3, lateral_ratio=0.85)),
    ("m4", ns.Contact.isotropic(1e4)),
    ("m4", ns.Contact.isotropic(1e6)),
])
def test_null_positions_match_fe(multi75, model, contact):
    ops = ns.operating_points(multi75, contact, model)
    L = multi75.length
    spec_p = spec_for(multi75, contact, ns.Drive(sample_normal=1.0), model)
    spec_e = spec_for(multi75, contact, ns.Drive.body_electrostatic(1.0, 1.0), model)
    w_c = 2 * math.pi * ops.resonance.frequency
    w_q = 2 * math.pi * ops.quasistatic_hz
    checks = [(ops.d_ns, spec_p, w_c, "z", (0.8, 1.0)), (ops.s_ns, spec_p, w_c, "dz", (0.05, 0.9)),
              (ops.d_esbs, spec_e, w_q, "z", (0.8, 1.0)), (ops.s_esbs, spec_e, w_q, "dz", (0.05, 0.9))]
    for point, spec, w, qty, (a, b) in checks:
        if point.kind != "interior":
            continue
        x_fe = fe_min_position(spec, w, window=(a * L, b * L), quantity=qty)
        # paper: null positions agree to ≤ 3e-4 L; both solvers here are far more accurate (1e-7 L)
        assert abs(point.x_over_l - x_fe / L) <= 1e-7, (point, x_fe / L)
