"""The beam-model numbers that docs/theory/disagreements.md states are what the code computes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import nullspot as ns

PAGE = (Path(__file__).resolve().parents[1] / "docs" / "theory" / "disagreements.md").read_text(encoding="utf-8")


def stated(pattern: str) -> float:
    m = re.search(pattern, PAGE)
    assert m, f"the page no longer states {pattern!r}"
    return float(m.group(1))


def test_fig_s3_onset_as_stated():
    from nullspot.figures.stiffness import sweep
    from nullspot.studies.sweeps import transitions_of

    ds = sweep(ns.preset("multi75e-g"), "cone-full", (1e2, 1e6), 40)  # the Fig. S3b sweep
    born = [t for t in transitions_of(ds) if t["point"] == "d_esbs" and t["event"] == "born"]
    # the page quotes the located transition to 10 N/m
    assert born[0]["k1"] / 1e3 == pytest.approx(stated(r"free end at \*\*k1 = ([\d.]+) kN/m\*\*"), abs=0.01)


def test_rebound_and_k_cone_as_stated():
    from nullspot.studies.calibration import calibrate_cone

    p = ns.preset("multi75e-g")
    ops = ns.operating_points(p, ns.Contact.isotropic(1e5, tip_model="cone-full"), "m4")
    assert ops.rebound == pytest.approx(stated(r"N/m is \*\*([\d.]+)\*\*, not 0.17"), abs=5e-4)
    k_cone = calibrate_cone(p, 0.17, 1e5, "kcone")["value_n_per_m"] / 1e3
    assert k_cone == pytest.approx(stated(r"is \*\*([\d.]+) kN/m\*\* for an explicit cone"), abs=0.005)
