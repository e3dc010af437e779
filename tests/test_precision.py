"""Double-precision solver vs a 40-digit evaluation of the paper's 6×6 closed form, across the
issue's range: k = 1e0…1e12 N/m and frequencies from quasistatic to above the third contact mode."""

import math

import numpy as np
import pytest

import nullspot as ns

from .reference.mp_reference import mp_fields


@pytest.mark.parametrize("k", [1.0, 1e3, 1e6, 1e9, 1e12])
@pytest.mark.parametrize("ratio", [0.0, 0.85])
def test_against_extended_precision(multi75, k, ratio):
    p = multi75
    c = ns.Contact(normal_stiffness=k, lateral_ratio=ratio, lateral_damping=1e-6)
    f_modes = ns.eigenfrequencies(ns.BeamModel(p, c, "m3"), 4)[0]
    between = [30e3, math.sqrt(f_modes[0] * f_modes[1]), math.sqrt(f_modes[1] * f_modes[2]),
               math.sqrt(f_modes[2] * f_modes[3])]
    near = list(f_modes[:3] * (1 + 2e-4))
    xs = np.array([0.1, 0.3, 0.5, 0.7, 0.9, 0.95, 0.97, 1.0]) * p.length
    for f in between + near:
        ds = ns.solve(p, c, ns.Drive(sample_normal=1e-12, tip_force=1e-10), [f], xs, "m3", orders=(0,))
        ref = np.array(mp_fields(p.length, p.flexural_rigidity, p.lever_mass, p.air_damping,
                                 p.contact_position, p.tip_height, p.tilt, k, c.k2, c.normal_damping,
                                 c.lateral_damping, 1e-12, 1e-10, 2 * math.pi * f, xs))
        err = np.max(np.abs(ds.z.values[0] - ref)) / np.max(np.abs(ref))
        # expected loss ~1e-16·e^{|α|L} (≤ 1e-11 up to the third mode), times f/|f − f_n| within a
        # resonance, where any solver's result is that much more sensitive to its inputs
        amplification = max(f / abs(f - fn) for fn in f_modes)
        assert err <= 1e-9 * max(1.0, amplification / 100), (k, ratio, f, err)
