"""SEM measurement under shot noise: the end model is chosen by comparing fits, nothing absurd is
ever reported, the uncertainties cover the error on a ladder of noise levels, and a rotated tip's
apex comes from the side view.

Coverage measured with 12 renderings per level (random rotation ±4°, 0–7 streaks, blur 1–2 px;
L, w, Δx from the top view and H, Δx, t from the side view, 72 values per level), fraction with
|error| ≤ 2σ (largest |error|/σ): no shot noise 1.00 (1.4), 100 e/px 1.00 (1.4), 30 e/px 1.00
(1.2), 10 e/px 1.00 (1.9), 6 e/px 1.00 (1.8), 3 e/px 0.99 (2.4); at 2 e/px 3 of 12 side views
refuse with an error and the rest cover 0.92 (2.5; H 0.67). The test repeats a smaller sample of
the ladder down to 3 e/px (electrons per pixel on the lever body).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from nullspot import sem
from nullspot.sem.measurement import Measurement
from nullspot.sem.sanity import check_top_view

#: Electrons per pixel on the lever body (None: no shot noise) of the coverage ladder.
LADDER = (None, 30, 6, 3)
SMALL = sem.LeverGeometry(length_um=125.0)
TOP_SHAPE, SIDE_SHAPE = (448, 640), (360, 480)


def _nuisances(seed: int, electrons):
    rng = np.random.default_rng(1000 + seed)
    return dict(rotation_deg=float(rng.uniform(-4, 4)), streaks=int(rng.integers(0, 8)),
                blur_px=float(rng.uniform(1.0, 2.0)), electrons_per_px=electrons, seed=seed)


@pytest.mark.parametrize("shape", ["trapezoid", "rectangle", "triangle"])
@pytest.mark.parametrize("electrons", [6, 3])
def test_end_shape_chosen_by_comparing_fits(shape, electrons):
    g = dataclasses.replace(SMALL, end_shape=shape, end_taper_um=14.0 if shape == "triangle" else 8.0)
    im = sem.render_top_view(g, shape=TOP_SHAPE, rotation_deg=2.0, electrons_per_px=electrons, seed=1, streaks=4,
                             blur_px=1.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sem.SEMWarning)
        r = sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px))
    assert r.end_shape == shape
    assert abs(r.length.value - g.length_um) < 3 * r.length.error
    bic = r.features["end_bic"]
    assert set(bic) == {"rectangle", "triangle", "trapezoid"}


@pytest.mark.parametrize("electrons,seed", [(1.0, 1), (1.0, 3), (0.5, 2)])
def test_hopeless_noise_is_an_error_or_a_right_number(electrons, seed):
    """Below ~2 electrons/px a view either fails with a SEMError or is still right: never absurd."""
    im = sem.render_top_view(SMALL, shape=TOP_SHAPE, rotation_deg=2.0, electrons_per_px=electrons, seed=seed,
                             streaks=4, blur_px=1.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sem.SEMWarning)
        try:
            r = sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px))
        except sem.SEMError:
            return
    assert abs(r.length.value - SMALL.length_um) < 4 * r.length.error
    assert abs(r.width.value - SMALL.width_um) < 4 * r.width.error


def test_implausible_geometry_is_an_error():
    im = sem.render_top_view(SMALL, shape=TOP_SHAPE, seed=2)
    r = sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px))
    for change, match in ((dict(length=Measurement(9000.0, 0.3)), "lever length"),
                          (dict(width=Measurement(0.5, 0.3)), "width/length"),
                          (dict(tip_setback=Measurement(80.0, 0.3)), "tip setback")):
        with pytest.raises(sem.ImplausibleGeometryError, match=match):
            check_top_view(dataclasses.replace(r, **change), TOP_SHAPE)


def test_rotated_tip_apex_from_the_side_view():
    """A tip rotated 11° has its footprint centre H tan β = 2.33 µm behind the apex (Δx 6.6σ off
    from the top view alone); with the side view the merged Δx is right within its error."""
    g = dataclasses.replace(SMALL, tip_axis_tilt_deg=11.0)
    top = sem.measure_top_view(sem.from_array(sem.render_top_view(g, shape=TOP_SHAPE, seed=3).data, 0.3))
    side = sem.measure_side_view(sem.from_array(sem.render_side_view(g, shape=SIDE_SHAPE, seed=4).data, 0.1))
    assert top.tip_setback.value - g.tip_setback_um > 4 * top.tip_setback.error  # the footprint centre alone
    assert side.tip_base_offset.value == pytest.approx(g.tip_base_shift_um, abs=3 * side.tip_base_offset.error)
    assert side.tip_axis_tilt.value == pytest.approx(11.0, abs=3 * side.tip_axis_tilt.error)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sem.SEMWarning)
        geom = sem.combine(top, side)
    assert abs(geom.tip_setback.value - g.tip_setback_um) < 3 * geom.tip_setback.error
    assert any("rotated" in n for n in geom.notes)


def _errors(electrons, seeds):
    """(measured − true) / stated σ of L, w, Δx (top) and H, Δx, t (side) over ``seeds``."""
    z = []
    g = SMALL
    for seed in seeds:
        kw = _nuisances(seed, electrons)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sem.SEMWarning)
            t = sem.measure_top_view(sem.from_array(sem.render_top_view(g, shape=TOP_SHAPE, **kw).data, 0.3))
            s = sem.measure_side_view(sem.from_array(sem.render_side_view(g, shape=SIDE_SHAPE, **kw).data, 0.1))
        for m, truth in ((t.length, g.length_um), (t.width, g.width_um), (t.tip_setback, g.tip_setback_um),
                         (s.tip_height, g.tip_height_um), (s.tip_setback, g.tip_setback_um),
                         (s.thickness, g.thickness_um)):
            if m is not None:
                z.append((m.value - truth) / m.error)
    return np.asarray(z)


@pytest.mark.parametrize("electrons", LADDER, ids=[f"e{e}" for e in LADDER])
def test_uncertainties_cover_the_error_on_the_noise_ladder(electrons):
    """At every noise level ≥ 80 % of |error| ≤ 2σ in 4 renderings (24 values; the 30-rendering
    study gives ≥ 0.90, see the module notes) and none beyond 4σ."""
    z = _errors(electrons, range(4))
    assert z.size >= 20
    assert np.mean(np.abs(z) <= 2.0) >= 0.80, np.round(z, 2)
    assert np.max(np.abs(z)) < 4.0, np.round(z, 2)
