"""Top view: synthetic SEM images with known geometry recover L, w, Δx within TOL_PX pixels.

Measured accuracy on these cases (px): L ≤ 0.8, w ≤ 1.6, Δx ≤ 1.7 (the bias is the SEM edge
brightening pushing each half-level edge outward by ~0.5 px, more with more blur).
"""

import math
import warnings

import numpy as np
import pytest

from nullspot import sem
from nullspot.errors import NullspotError

TOL_PX = 2.0  #: stated tolerance for L, w, Δx from the top view

CASES = {
    "clean": dict(),
    "noisy-blurred-rotated": dict(rotation_deg=3.0, noise=0.06, blur_px=2.0, seed=2),
    "uneven-background-streaks": dict(rotation_deg=-2.0, background_gradient=0.3, streaks=12, seed=7),
    "chip-top": dict(chip_side="top", shape=(1024, 768), rotation_deg=-4.0, seed=3),
    "chip-right": dict(chip_side="right", rotation_deg=2.0, seed=4),
    "chip-bottom": dict(chip_side="bottom", shape=(1024, 768), rotation_deg=1.0, seed=5),
    "rectangle-end": dict(geometry=sem.LeverGeometry(end_shape="rectangle", tip_setback_um=15.0), seed=6),
    "triangle-end": dict(geometry=sem.LeverGeometry(end_shape="triangle", end_taper_um=14.0, length_um=200.0,
                                                   width_um=35.0), rotation_deg=1.5, seed=8),
}


def _measure(kw):
    kw = dict(kw)
    g = kw.pop("geometry", sem.LeverGeometry())
    im = sem.render_top_view(g, **kw)
    return g, im, sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px))


@pytest.mark.parametrize("name", list(CASES))
def test_top_view_recovers_geometry(name):
    g, im, r = _measure(CASES[name])
    s = im.scale_um_per_px
    assert abs(r.length.value - g.length_um) / s < TOL_PX
    assert abs(r.width.value - g.width_um) / s < TOL_PX
    assert abs(r.tip_setback.value - g.tip_setback_um) / s < TOL_PX
    assert r.end_shape == g.end_shape
    assert abs(r.rotation_deg - (im.truth["rotation_deg"] + {"left": 0, "top": 90, "right": 180, "bottom": -90}[
        im.truth["chip_side"]]) + 360) % 360 < 0.1 or abs(
        (r.rotation_deg - im.truth["rotation_deg"] - {"left": 0, "top": 90, "right": 180, "bottom": -90}[im.truth["chip_side"]]) % 360 - 360) < 0.1
    # uncertainties: the edge-localisation error × scale, of the order of the actual error
    for m in (r.length, r.width, r.tip_setback):
        assert 0.5 <= m.error_px <= 3.0
        assert math.isclose(m.error, m.error_px * s)
    assert r.chip_side == im.truth["chip_side"]


def test_end_shape_dimensions():
    g, im, r = _measure(dict(seed=11))
    s = im.scale_um_per_px
    assert abs(r.end_width.value - g.end_width_um) / s < TOL_PX
    assert abs(r.end_taper_length.value - g.end_taper_um) / s < TOL_PX


def test_apex_override_and_json():
    g, im, _ = _measure(dict(seed=12))
    ax, ay = im.truth["apex_px"]
    r = sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px), apex_px=(ax, ay))
    assert abs(r.tip_setback.value - g.tip_setback_um) / im.scale_um_per_px < 1.0
    d = r.as_dict()
    for key in ("length_um", "length_err_um", "width_um", "width_err_um", "tip_setback_um", "tip_setback_err_um"):
        assert key in d and np.isfinite(d[key])


def test_tip_not_visible_warns_and_leaves_setback_unmeasured():
    im = sem.render_top_view(tip_visible=False, seed=3)
    with pytest.warns(sem.TipNotVisibleWarning, match="no tip visible"):
        r = sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px))
    assert r.tip_setback is None
    assert abs(r.length.value - 225.0) / im.scale_um_per_px < TOL_PX
    with pytest.warns(sem.SEMWarning, match="tip setback not measured"):
        geom = sem.combine(r)
    assert "base probe" in geom.sources["tip_setback"] and math.isnan(geom.tip_setback.error)


def test_free_end_at_border_is_an_error():
    im = sem.render_top_view(sem.LeverGeometry(length_um=290.0), seed=1)
    with pytest.raises(sem.LeverCutOffError, match="free end of the lever touches the image border"):
        sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px))


def test_side_edge_at_border_is_an_error():
    im = sem.render_top_view(clamp_px=(120, 30), seed=1)
    with pytest.raises(sem.LeverCutOffError, match="side edge"):
        sem.measure_top_view(sem.from_array(im.data, im.scale_um_per_px))


def test_no_scale_is_an_error(tmp_path):
    im = sem.render_top_view(seed=1)
    p = im.save(tmp_path / "noscale.tif", flavor="none")
    image = sem.load_image(p)
    assert image.scale_um_per_px is None
    with pytest.raises(sem.ScaleError, match="no pixel size"):
        sem.measure_top_view(image)
    assert issubclass(sem.ScaleError, NullspotError)


def test_no_chip_is_an_error():
    data = np.full((300, 400), 0.1)
    data[140:170, 50:350] = 0.6
    with pytest.raises(sem.FeatureNotFoundError, match="no chip"):
        sem.measure_top_view(sem.from_array(data, 0.3))


def test_blank_image_is_an_error():
    with pytest.raises(sem.SEMError, match="blank"):
        sem.from_array(np.zeros((50, 50)), 0.3)


def test_rotation_sweep_is_stable():
    errs = []
    for i, rot in enumerate((-5.0, -2.5, 0.7, 4.0)):
        g, im, r = _measure(dict(rotation_deg=rot, seed=20 + i))
        errs.append(abs(r.length.value - g.length_um) / im.scale_um_per_px)
        assert abs(r.rotation_deg - rot) < 0.05
    assert max(errs) < TOL_PX
