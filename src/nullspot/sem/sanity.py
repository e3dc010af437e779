"""Physical sanity of a measured probe geometry: a value outside these bounds is an error, not a number.

The bounds are those of real AFM probes and of the image itself, wide enough for every commercial
lever and tip (rectangular levers 50–500 µm long, pyramidal or conical tips), narrow enough that a
mis-detected feature — two edges intersected far away, a tip found on the chip — cannot pass:

- the lever lies inside the image: L ≤ the image diagonal; w < the image's shorter side;
- a lever is longer than wide: 0.02 ≤ w/L ≤ 0.8; the free end's flat face is not wider than the
  lever and its taper not longer than half the lever;
- the tip sits on the lever: 0 < Δx < L/2;
- a pyramid or cone: half-angle 3°–45° (aspect H / base width 0.5–10), thicker than the lever is
  thick, its base inside the lever's width, and shorter than the lever is long.
"""

from __future__ import annotations

import math

from .errors import ImplausibleGeometryError

#: Bounds (inclusive) of the ratios and angles checked.
WIDTH_OVER_LENGTH = (0.02, 0.8)
TIP_HALF_ANGLE_DEG = (3.0, 45.0)


def _fail(what: str, value: str, allowed: str) -> None:
    raise ImplausibleGeometryError(f"measured {what} = {value} is not a probe ({allowed}); the measurement failed — "
                                   "check the overlay (--png)")


def check_top_view(top, shape_px: tuple[int, int]) -> None:
    """Raise :class:`ImplausibleGeometryError` when a top-view measurement is not a real lever."""
    s = top.scale_um_per_px
    ny, nx = shape_px
    L, w = top.length.value, top.width.value
    diag = math.hypot(nx, ny) * s
    if not 0 < L <= diag:
        _fail("lever length L", f"{L:.4g} µm", f"0 < L ≤ the image diagonal {diag:.4g} µm")
    if not 0 < w < min(nx, ny) * s:
        _fail("lever width w", f"{w:.4g} µm", f"0 < w < the image's shorter side {min(nx, ny) * s:.4g} µm")
    lo, hi = WIDTH_OVER_LENGTH
    if not lo <= w / L <= hi:
        _fail("width/length w/L", f"{w / L:.3g}", f"{lo:g} ≤ w/L ≤ {hi:g}")
    if top.end_width.value > 1.05 * w:
        _fail("free-end face width", f"{top.end_width.value:.4g} µm", f"≤ the lever width {w:.4g} µm")
    if not 0 <= top.end_taper_length.value <= 0.5 * L:
        _fail("free-end taper length", f"{top.end_taper_length.value:.4g} µm", f"0 … L/2 = {0.5 * L:.4g} µm")
    if top.tip_setback is not None and not 0 < top.tip_setback.value < 0.5 * L:
        _fail("tip setback Δx (top view)", f"{top.tip_setback.value:.4g} µm", f"0 < Δx < L/2 = {0.5 * L:.4g} µm")


def check_side_view(side, shape_px: tuple[int, int]) -> None:
    """Raise :class:`ImplausibleGeometryError` when a side-view measurement is not a real tip."""
    s = side.scale_um_per_px
    ny, nx = shape_px
    H = side.tip_height.value
    if not 0 < H <= math.hypot(nx, ny) * s:
        _fail("tip height H", f"{H:.4g} µm", f"0 < H ≤ the image diagonal {math.hypot(nx, ny) * s:.4g} µm")
    lo, hi = TIP_HALF_ANGLE_DEG
    a = side.tip_half_angle.value
    if not lo <= a <= hi:
        _fail("tip half-angle", f"{a:.3g}°", f"{lo:g}°–{hi:g}°, i.e. H / base width "
              f"{1 / (2 * math.tan(math.radians(hi))):.2g}–{1 / (2 * math.tan(math.radians(lo))):.2g}")
    if side.thickness is not None and not 0 < side.thickness.value < H:
        _fail("lever thickness t", f"{side.thickness.value:.4g} µm", f"0 < t < the tip height {H:.4g} µm")


def check_geometry(geom) -> None:
    """Raise :class:`ImplausibleGeometryError` when the merged views do not make one probe."""
    L, w, H, dx = geom.length.value, geom.width.value, geom.tip_height.value, geom.tip_setback.value
    if not 0 < dx < 0.5 * L:
        _fail("tip setback Δx", f"{dx:.4g} µm", f"0 < Δx < L/2 = {0.5 * L:.4g} µm")
    if not H < L:
        _fail("tip height H", f"{H:.4g} µm", f"H < the lever length {L:.4g} µm")
    if geom.tip_half_angle is not None:
        base = H * math.tan(math.radians(geom.tip_half_angle.value))
        if base > 0.5 * w * 1.05:
            _fail("tip base half-width H tan α", f"{base:.4g} µm", f"≤ half the lever width {0.5 * w:.4g} µm")
