"""SEM-like test images rendered from a known lever geometry.

Used by the tests and useful to users who want to check the pipeline (and its pixel tolerance) at
their own magnification before trusting it on real images: render, measure, compare.

The renderer draws the lever, the chip and the tip analytically with 5×5 supersampling at edges,
adds the SEM's edge brightening, then the nuisances of real images (:class:`Nuisances`): Gaussian
blur (beam/focus), an uneven background (detector shading), horizontal charging streaks, rotation
of the lever by a few degrees, amplifier noise and detector shot noise (Poisson statistics of a
given number of detected electrons per pixel); it returns 8-bit data like most SEM TIFFs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SEMError


@dataclass(frozen=True)
class LeverGeometry:
    """The true geometry drawn by the renderer (µm, degrees).

    The lever runs from the clamp (chip edge, u = 0) to the free end (u = ``length_um``); its end
    is ``"rectangle"``, ``"trapezoid"`` (corners cut over ``end_taper_um`` down to
    ``end_width_um``) or ``"triangle"`` (pointed, taper over ``end_taper_um``). The tip is a
    square pyramid of height ``tip_height_um`` whose apex sits ``tip_setback_um`` behind the
    free end, with flank half-angle ``tip_half_angle_deg``; a rotated tip (``tip_axis_tilt_deg``
    β > 0) has its base centre H tan β behind the apex (towards the clamp), its sections sheared.
    """

    length_um: float = 225.0
    width_um: float = 28.0
    thickness_um: float = 3.0
    tip_height_um: float = 12.0
    tip_setback_um: float = 10.9
    tip_half_angle_deg: float = 20.0
    end_shape: str = "trapezoid"
    end_taper_um: float = 8.0
    end_width_um: float = 12.0
    tip_axis_tilt_deg: float = 0.0

    def half_width(self, u: np.ndarray) -> np.ndarray:
        """Half-width of the top-view outline at axial position u (0 outside the lever)."""
        w2 = self.width_um / 2.0
        if self.end_shape == "rectangle":
            hw = np.full_like(u, w2, dtype=float)
        else:
            we2 = 0.0 if self.end_shape == "triangle" else self.end_width_um / 2.0
            if self.end_shape not in ("trapezoid", "triangle"):
                raise SEMError(f"unknown end_shape {self.end_shape!r}; use rectangle, trapezoid or triangle")
            u0 = self.length_um - self.end_taper_um
            frac = np.clip((u - u0) / self.end_taper_um, 0.0, 1.0)
            hw = w2 + (we2 - w2) * frac
        return np.where((u >= 0) & (u <= self.length_um), hw, 0.0)

    @property
    def tip_base_half_um(self) -> float:
        """Half-width of the tip's base, H · tan(half-angle) (µm)."""
        return self.tip_height_um * math.tan(math.radians(self.tip_half_angle_deg))

    @property
    def tip_base_shift_um(self) -> float:
        """Apex − base centre along the lever (> 0: the apex is nearer the free end)."""
        return self.tip_height_um * math.tan(math.radians(self.tip_axis_tilt_deg))


@dataclass(frozen=True)
class Nuisances:
    """What a real SEM adds to the ideal picture (intensities: background 0.12, lever 0.5, 1 = white).

    ``electrons_per_px``: mean number of detected electrons per pixel on the lever body; the image
    is then Poisson counts scaled back (None: no shot noise). ``noise``: σ of additive amplifier
    noise (plus a signal-dependent part of σ/2·√I).
    """

    blur_px: float = 1.2
    noise: float = 0.03
    background_gradient: float = 0.1
    streaks: int = 0
    streak_amplitude: float = 0.25
    electrons_per_px: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.blur_px >= 0 and self.noise >= 0 and self.streaks >= 0):
            raise SEMError("blur_px, noise and streaks must be ≥ 0")
        if self.electrons_per_px is not None and not self.electrons_per_px > 0:
            raise SEMError(f"electrons_per_px must be positive, got {self.electrons_per_px!r}")

    def apply(self, img: np.ndarray) -> np.ndarray:
        """The rendered intensities with blur, shading, streaks and noise, as 8-bit data."""
        from scipy.ndimage import gaussian_filter

        rng = np.random.default_rng(self.seed)
        ny, nx = img.shape
        if self.blur_px > 0:
            img = gaussian_filter(img, self.blur_px)
        yy, xx = np.mgrid[0:ny, 0:nx]
        if self.background_gradient:
            g = self.background_gradient
            img = img * (1.0 + 0.5 * g * (xx / nx - 0.5)) + g * (0.6 * xx / nx + 0.4 * ((yy / ny - 0.5) * 2) ** 2)
        for _ in range(int(self.streaks)):
            r = int(rng.integers(0, ny))
            c0 = int(rng.integers(0, nx // 2))
            thick = int(rng.integers(1, 3))
            decay = float(rng.uniform(0.1, 0.5)) * nx
            prof = self.streak_amplitude * np.exp(-np.clip(np.arange(nx) - c0, 0, None) / decay) * (np.arange(nx) >= c0)
            img[r:r + thick] += prof[None, :]
        if self.electrons_per_px is not None:
            per_unit = self.electrons_per_px / 0.5  # electrons per unit intensity (lever body = 0.5)
            img = rng.poisson(np.clip(img, 0, None) * per_unit) / per_unit
        if self.noise > 0:
            img = (img + rng.normal(0.0, self.noise, img.shape)
                   + rng.normal(0.0, self.noise * 0.5, img.shape) * np.sqrt(np.clip(img, 0, None)))
        return np.clip(np.round(np.clip(img, 0, 1) * 255), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class SyntheticImage:
    """A rendered image (uint8), its pixel size and the true positions used to draw it."""

    data: np.ndarray
    scale_um_per_px: float
    geometry: LeverGeometry
    truth: dict[str, Any] = field(default_factory=dict)

    def save(self, path: str | Path, flavor: str = "zeiss") -> Path:
        """Write as a TIFF with the pixel size in an SEM tag (see :func:`images.write_tiff`)."""
        from .images import write_tiff

        return write_tiff(path, self.data, self.scale_um_per_px, flavor)


def _render(shape, origin_px, rotation_deg, scale, shade, ss=5):
    """Pixel values of ``shade(u, v)`` (lever-frame µm) with ss×ss supersampling at edges only."""
    from scipy.ndimage import maximum_filter, minimum_filter

    ny, nx = shape
    th = math.radians(rotation_deg)
    c, sn = math.cos(th), math.sin(th)

    def uv(x, y):
        X = (x - origin_px[0]) * scale
        Y = (y - origin_px[1]) * scale
        return X * c + Y * sn, -X * sn + Y * c

    yy, xx = np.mgrid[0:ny, 0:nx].astype(np.float64)
    img = shade(*uv(xx, yy))
    varies = maximum_filter(img, 3) != minimum_filter(img, 3)
    iy, ix = np.nonzero(varies)
    off = (np.arange(ss) + 0.5) / ss - 0.5
    oy, ox = [a.ravel() for a in np.meshgrid(off, off, indexing="ij")]
    sub = shade(*uv(ix[:, None] + ox[None, :], iy[:, None] + oy[None, :]))
    img[iy, ix] = sub.mean(axis=1)
    return img


def render_top_view(
    geometry: LeverGeometry | None = None,
    *,
    scale_um_per_px: float = 0.3,
    shape: tuple[int, int] = (768, 1024),
    clamp_px: tuple[float, float] | None = None,
    rotation_deg: float = 0.0,
    chip_side: str = "left",
    tip_visible: bool = True,
    **nuisances: Any,
) -> SyntheticImage:
    """A top view (looking at the tip side when ``tip_visible``) of lever, chip and tip.

    ``nuisances`` are the fields of :class:`Nuisances` (blur_px, noise, electrons_per_px, ...).

    ``clamp_px = (x, y)`` is where the lever axis meets the chip edge, in the frame drawn with the
    chip on the left (default: 12 % from the chip side, centred), before the image is turned so
    the chip is on ``chip_side``; ``rotation_deg`` rotates the lever about that point. The true
    positions in the final image are in ``truth``.
    """
    g = geometry or LeverGeometry()
    ny, nx = shape
    s = float(scale_um_per_px)
    sides = {"left": 0, "top": 1, "right": 2, "bottom": 3}
    if chip_side not in sides:
        raise SEMError(f"chip_side must be one of {', '.join(sides)}, got {chip_side!r}")
    # Render with the chip on the left, then rotate the array clockwise by k × 90°.
    k = sides[chip_side]
    rshape = (ny, nx) if k % 2 == 0 else (nx, ny)
    cx, cy = clamp_px if clamp_px is not None else (0.12 * rshape[1], rshape[0] / 2.0)
    truth: dict[str, Any] = {}
    b = g.tip_base_half_um
    ua = g.length_um - g.tip_setback_um
    shift = g.tip_base_shift_um
    # angles from the apex to the base corners (+u, +v, −u, −v of the base centre), ascending
    corners = np.sort(np.arctan2([0.0, b, 0.0, -b], [b - shift, -shift, -b - shift, -shift]))[:3]
    levels = np.array([0.70, 0.78, 0.92, 0.85])

    def shade(u, v):
        hw = g.half_width(u)
        lever = (np.abs(v) <= hw) & (u >= 0)
        chip = u < 0
        img = np.full(u.shape, 0.12)
        img[chip] = 0.42
        img[lever] = 0.5
        edge = 0.6  # µm of edge brightening
        inner = np.minimum(hw - np.abs(v), g.length_um - u)
        img[lever & (inner < edge) & (u > edge)] = 0.72
        img[chip & (u > -edge)] = 0.62
        if tip_visible:
            du, dv = u - (ua - shift), v  # from the base centre
            inside = (np.abs(du) + np.abs(dv) <= b) & lever  # pyramid footprint, base edges at 45°
            # facets: the footprint split by the lines from the (projected) apex to the base corners
            ang = np.arctan2(dv, du - shift)
            facet = np.digitize(ang, corners)
            img[inside] = levels[facet[inside]]
            img[((du - shift) ** 2 + dv**2 < (0.08 * b) ** 2) & inside] = 1.0
        return img

    img = _render(rshape, (cx, cy), rotation_deg, s, shade)
    img = np.rot90(img, k=-k) if k else img
    data = Nuisances(**nuisances).apply(img.copy())
    th = math.radians(rotation_deg)
    def to_px(uu, vv):
        x = cx + (uu * math.cos(th) - vv * math.sin(th)) / s
        y = cy + (uu * math.sin(th) + vv * math.cos(th)) / s
        rows = rshape[0]
        for _ in range(k):  # clockwise 90°: (x, y) -> (rows - 1 - y, x); rows <-> cols
            x, y, rows = rows - 1 - y, x, (rshape[1] if rows == rshape[0] else rshape[0])
        return float(x), float(y)
    truth.update(
        clamp_px=to_px(0.0, 0.0),
        free_end_px=to_px(g.length_um, 0.0),
        apex_px=to_px(g.length_um - g.tip_setback_um, 0.0) if tip_visible else None,
        rotation_deg=rotation_deg,
        chip_side=chip_side,
    )
    return SyntheticImage(data, s, g, truth)


def render_side_view(
    geometry: LeverGeometry | None = None,
    *,
    scale_um_per_px: float = 0.1, shape: tuple[int, int] = (600, 800),
    free_end_px: tuple[float, float] | None = None, rotation_deg: float = 0.0, tip_visible: bool = True,
    **nuisances: Any,
) -> SyntheticImage:
    """A side view of the lever's free-end part: the lever band (thickness) and the tip below it.

    The lever enters from the left border (its base is off-image, as at high magnification);
    ``free_end_px = (x, y)`` is where the lever's underside meets its free end.
    """
    g = geometry or LeverGeometry()
    ny, nx = shape
    s = float(scale_um_per_px)
    if free_end_px is None:
        free_end_px = (0.8 * nx, 0.35 * ny)
    ex, ey = free_end_px
    # frame with origin at the clamp: u along the lever, v downwards (toward the tip) in µm
    ox = ex - g.length_um / s * math.cos(math.radians(rotation_deg))
    oy = ey - g.length_um / s * math.sin(math.radians(rotation_deg))
    ua = g.length_um - g.tip_setback_um
    b = g.tip_base_half_um

    def shade(u, v):
        lever = (u >= 0) & (u <= g.length_um) & (v <= 0) & (v >= -g.thickness_um)
        img = np.full(u.shape, 0.12)
        img[lever] = 0.5
        edge = 0.3
        img[lever & ((v > -edge) | (v < -g.thickness_um + edge) | (u > g.length_um - edge))] = 0.7
        if tip_visible:
            half = b * (1.0 - v / g.tip_height_um)
            centre = ua - g.tip_base_shift_um * (1.0 - v / g.tip_height_um)
            tip = (v > 0) & (v <= g.tip_height_um) & (np.abs(u - centre) <= half)
            img[tip] = 0.62 + 0.2 * (v[tip] / g.tip_height_um)
            img[tip & (half - np.abs(u - centre) < edge)] = 0.9
        return img

    img = _render((ny, nx), (ox, oy), rotation_deg, s, shade)
    data = Nuisances(**nuisances).apply(img.copy())
    th = math.radians(rotation_deg)
    def to_px(uu, vv):
        return (float(ox + (uu * math.cos(th) - vv * math.sin(th)) / s),
                float(oy + (uu * math.sin(th) + vv * math.cos(th)) / s))
    truth = dict(
        free_end_px=to_px(g.length_um, 0.0),
        apex_px=to_px(ua, g.tip_height_um) if tip_visible else None,
        rotation_deg=rotation_deg,
    )
    return SyntheticImage(data, s, g, truth)
