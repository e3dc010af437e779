"""The default positions of `acquire` cover the virtual model's operating points, and the adaptive
search stays on the stage grid (issue #10, acquisition details)."""

import numpy as np
import pytest

from nullspot.instrument.adaptive import adaptive_d_ns
from nullspot.instrument.virtual import VirtualConfig, VirtualInstrument
from nullspot.instrument.workflow import model_positions_um


@pytest.mark.parametrize("detection", ["displacement", "slope"])
def test_default_span_covers_the_predicted_blind_spots(detection):
    inst = VirtualInstrument(VirtualConfig(detection=detection))
    loads = [250.0, 1750.0]
    pos = np.array(model_positions_um(inst, loads))
    free_end = inst.position_of(inst.config.probe.length)
    assert pos.size == 30 and np.allclose(np.diff(pos), 1.0)
    assert pos.max() <= free_end - 1.0 + 1e-9  # no spot centred beyond (or at) the free end
    for load in loads:
        t = inst.truth(load, (pos.min(), pos.max()))
        # every blind spot and the null that lies on the lever is inside the span, not extrapolated
        for v in [t["ns_um"], *t["esbs_um"].values()]:
            if v is not None and v <= free_end - 1.0:
                assert pos.min() <= v <= pos.max(), (load, v, pos.min(), pos.max())


def test_instruments_without_a_model_keep_the_old_default():
    class Plain:
        stage_resolution_um = 0.1

    assert model_positions_um(Plain(), [1000.0]) is None


def test_adaptive_search_never_steps_finer_than_the_stage():
    inst = VirtualInstrument(VirtualConfig(detection="slope"))
    inst.stage_resolution_um = 0.5
    r = adaptive_d_ns(inst, 1000.0, (0.0, 20.0), tol_um=1e-4, max_points=12)
    p = np.array(r["positions_um"])
    k = p / 0.5
    assert np.allclose(k, np.round(k), atol=1e-9)  # on the grid lo + k·resolution
    assert np.unique(np.round(k)).size == p.size  # never a position twice
    assert len(p) == 12
