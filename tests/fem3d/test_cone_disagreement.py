"""The k_cone disagreement stated in `nullspot calibrate-cone --help` is what the beam model gives."""

import re

import pytest

import nullspot as ns
from nullspot.studies.calibration import calibrate_cone


def test_calibrate_cone_help_states_the_model_numbers():
    from nullspot.cli import calibrate_cone_cmd

    doc = calibrate_cone_cmd.__doc__
    m = re.search(r"k_cone ≈ ([\d.]+) kN/m \(explicit cone\) or k2 ≈ ([\d.]+) kN/m \(scalar\) at L = 225 µm\s+"
                  r"\(([\d.]+) / ([\d.]+) kN/m at the paper's 240 µm", doc)
    assert m, doc
    kc225, k2225, kc240, k2240 = (float(g) * 1e3 for g in m.groups())
    p = ns.preset("multi75e-g")
    for probe, kc, k2 in ((p, kc225, k2225), (p.replace(length=240e-6), kc240, k2240)):
        assert calibrate_cone(probe, 0.17, 1e5, "kcone")["value_n_per_m"] == pytest.approx(kc, rel=0.03)
        assert calibrate_cone(probe, 0.17, 1e5, "k2")["value_n_per_m"] == pytest.approx(k2, rel=0.03)
    assert "≈ 2 kN/m" in doc  # the paper's value stays visible next to them
