"""Side view: H, the tip half-angle, Δx and the thickness from synthetic images.

Measured accuracy (px at 0.1 µm/px): H ≤ 2.6, Δx ≤ 0.6, t ≤ 1.4, half-angle ≤ 0.2°.
"""

import numpy as np
import pytest

from nullspot import sem

TOL_H_PX = 3.5  #: apex from flank intersection: flank errors are amplified by 1/(2 sin α)
TOL_PX = 2.0
TOL_ANGLE_DEG = 1.0

CASES = {
    "clean": dict(),
    "noisy-blurred-streaks": dict(rotation_deg=-3.0, streaks=8, noise=0.06, blur_px=2.0, background_gradient=0.2, seed=3),
    "sharp-tip": dict(rotation_deg=4.0, seed=4, geometry=sem.LeverGeometry(tip_half_angle_deg=12, tip_height_um=15,
                                                                         tip_setback_um=15)),
    "thick-lever": dict(seed=5, geometry=sem.LeverGeometry(thickness_um=4.5, tip_height_um=10, tip_half_angle_deg=25)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_side_view_recovers_geometry(name):
    kw = dict(CASES[name])
    g = kw.pop("geometry", sem.LeverGeometry())
    im = sem.render_side_view(g, **kw)
    s = im.scale_um_per_px
    r = sem.measure_side_view(sem.from_array(im.data, s))
    assert abs(r.tip_height.value - g.tip_height_um) / s < TOL_H_PX
    assert abs(r.tip_setback.value - g.tip_setback_um) / s < TOL_PX
    assert abs(r.thickness.value - g.thickness_um) / s < TOL_PX
    assert abs(r.tip_half_angle.value - g.tip_half_angle_deg) < TOL_ANGLE_DEG
    assert abs(r.tip_axis_tilt.value) < TOL_ANGLE_DEG
    assert r.tip_height.error_px > 0.5 and r.tip_half_angle.unit == "deg"


def test_mirrored_side_view():
    im = sem.render_side_view(seed=9)
    r = sem.measure_side_view(sem.from_array(np.fliplr(im.data), im.scale_um_per_px))
    assert abs(r.tip_height.value - 12.0) / im.scale_um_per_px < TOL_H_PX
    assert abs(r.tip_setback.value - 10.9) / im.scale_um_per_px < TOL_PX


def test_tip_cut_off_is_an_error():
    im = sem.render_side_view(free_end_px=(640, 520), seed=1)
    with pytest.raises(sem.LeverCutOffError, match="tip touches the image border"):
        sem.measure_side_view(sem.from_array(im.data, im.scale_um_per_px))


def test_no_tip_is_an_error():
    im = sem.render_side_view(tip_visible=False, seed=1)
    with pytest.raises(sem.FeatureNotFoundError, match="no tip"):
        sem.measure_side_view(sem.from_array(im.data, im.scale_um_per_px))


def test_combine_top_and_side():
    g = sem.LeverGeometry()
    top = sem.measure_top_view(sem.from_array(sem.render_top_view(g, seed=1).data, 0.3))
    side = sem.measure_side_view(sem.from_array(sem.render_side_view(g, seed=2).data, 0.1))
    geom = sem.combine(top, side, tilt_deg=12.0)
    probe = geom.to_probe()
    assert abs(probe.tip_height * 1e6 - 12.0) < 0.35
    assert abs(probe.tip_setback * 1e6 - 10.9) < 0.3
    assert abs(probe.tilt - np.radians(12.0)) < 1e-12
    assert probe.spring_constant == 2.8 and probe.free_resonance == 75e3
    assert geom.sources["tip_setback"].startswith("top and side")
    d = geom.as_dict()
    assert {"length_um", "length_err_um", "tip_height_um", "tip_height_err_um", "thickness_um"} <= set(d)
