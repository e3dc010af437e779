"""The stage coordinate x = L − origin + p (one home for the virtual instrument and fit-sweep)."""

import numpy as np

import nullspot as ns
from nullspot.instrument.stage import lever_position_m, stage_position_um
from nullspot.instrument.virtual import VirtualConfig, VirtualInstrument


def test_stage_zero_sits_origin_behind_the_free_end_and_the_inverse_holds():
    L, origin = 225e-6, 35.0
    assert lever_position_m(L, origin, 0.0) == L - 35e-6
    assert np.isclose(stage_position_um(L, origin, L), origin)  # the free end is at p = origin
    p = np.linspace(-5, 40, 10)
    assert np.allclose(stage_position_um(L, origin, lever_position_m(L, origin, p)), p, atol=1e-9)


def test_virtual_instrument_places_its_spot_with_it():
    vi = VirtualInstrument(VirtualConfig(probe=ns.preset("multi75e-g"), stage_origin_from_end_um=20.0))
    assert np.isclose(vi.x_of(20.0), vi.config.probe.length)
