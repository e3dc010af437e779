"""Top view of the lever: clamp edge, free end, width, end shape and tip apex → L, w, Δx.

The lever is found as the largest bright object, which must include the chip (the lever's base)
touching one image border. In the lever frame (u from the clamp along the axis to the free end,
v across it) the measurement uses straight-edge fits to sub-pixel outline points:

- the two lateral edges → lever axis (their mean direction) and width w;
- the chip edge on both sides of the lever → the clamp, where the chip edge crosses the axis;
- the free end: its shape (rectangle, trapezoid or pointed triangle) is the model of the lever's
  width profile with the lowest BIC (:mod:`nullspot.sem.free_end`); then a flat end face is fitted
  as a line, a pointed end is the intersection of its two flanks, both inside the windows the
  profile fit sets and checked against its end position (an undecided shape widens L's error);
- the tip apex (visible when the lever is imaged from the tip side): the centroid of the bright
  tip footprint inside the lever; Δx = free end − apex along the axis. For a rotated tip the apex
  is not above the footprint's centre: :func:`~nullspot.sem.combine` moves it by the apex–base
  offset the side view measures.

L is clamp → free end along the axis. Every length carries the localisation errors of the edges
that define it (see :mod:`nullspot.sem.edges`: a floor ⊕ the fit residuals' scatter, so they grow
with the noise) times the pixel size. A result outside physical sanity is an error
(:mod:`nullspot.sem.sanity`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .edges import EDGE_FLOOR_PX, Edge, edge_floor_px, edge_sigma_px, fit_edge
from .errors import FeatureNotFoundError, LeverCutOffError, SEMWarning, TipNotVisibleWarning
from .images import SEMImage
from .measurement import Measurement, hypot_px
from .free_end import DECISIVE_BIC
from .sanity import check_top_view
from .segment import Segmentation, segment

#: Localisation error of the tip apex taken as the centroid of the tip footprint, px.
APEX_ERROR_PX = 1.0  # ⊕ the edge floor (the footprint outline is blurred like any edge)


@dataclass(frozen=True)
class TopView:
    """Result of :func:`measure_top_view` (lengths in µm with errors)."""

    length: Measurement
    width: Measurement
    tip_setback: Measurement | None
    end_shape: str  #: "rectangle", "trapezoid" or "triangle"
    end_width: Measurement  #: width of the flat end face (0 for a pointed end)
    end_taper_length: Measurement  #: axial length over which the end narrows (0 for a rectangle)
    tip_lateral_offset: Measurement | None  #: apex distance from the lever axis
    rotation_deg: float  #: lever axis angle in the image (x right, y down), degrees
    chip_side: str
    scale_um_per_px: float
    scale_source: str | None
    features: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    notes: tuple[str, ...] = ()
    #: where the apex came from: "footprint" (centre of the tip's footprint: the apex of an upright
    #: tip; a rotated tip's apex lies H tan β further, see :func:`~nullspot.sem.combine`) or "user"
    apex_from: str = "footprint"

    def as_dict(self) -> dict[str, Any]:
        """Length, width (and set-back when seen) with uncertainties, flat keys."""
        out: dict[str, Any] = {}
        out.update(self.length.as_dict("length"))
        out.update(self.width.as_dict("width"))
        if self.tip_setback is not None:
            out.update(self.tip_setback.as_dict("tip_setback"))
        if self.tip_lateral_offset is not None:
            out.update(self.tip_lateral_offset.as_dict("tip_lateral_offset"))
        out["end_shape"] = self.end_shape
        out.update(self.end_width.as_dict("end_width"))
        out.update(self.end_taper_length.as_dict("end_taper_length"))
        out["rotation_deg"] = round(self.rotation_deg, 4)
        out["chip_side"] = self.chip_side
        out["scale_um_per_px"] = self.scale_um_per_px
        out["scale_source"] = self.scale_source
        out["notes"] = list(self.notes)
        return out


# -- orientation helpers -------------------------------------------------------------------------
_SIDES = ("left", "top", "right", "bottom")


def _chip_side(mask: np.ndarray) -> str:
    cover = {
        "left": mask[:, 0].mean(), "right": mask[:, -1].mean(),
        "top": mask[0, :].mean(), "bottom": mask[-1, :].mean(),
    }
    side = max(cover, key=cover.get)
    if cover[side] < 0.25:
        raise FeatureNotFoundError(
            "no chip (lever base) found at an image border: the top view must show the clamp edge "
            "where the lever leaves the chip, with the chip running off one side of the image "
            f"(largest border coverage {cover[side]:.0%} on the {side})"
        )
    return side


def _to_chip_left(x: np.ndarray, y: np.ndarray, side: str, shape: tuple[int, int]):
    """Coordinates in the array turned so that the chip is on the left (np.rot90 k times)."""
    ny, nx = shape
    if side == "left":
        return x, y
    if side == "top":  # rot90 k=1: new_x = y, new_y = nx - 1 - x
        return y, nx - 1 - x
    if side == "right":
        return nx - 1 - x, ny - 1 - y
    return ny - 1 - y, x  # bottom, k=3


def _from_chip_left_vec(dx: float, dy: float, side: str) -> tuple[float, float]:
    if side == "left":
        return dx, dy
    if side == "top":
        return -dy, dx
    if side == "right":
        return -dx, -dy
    return dy, -dx


def _from_chip_left(x: float, y: float, side: str, shape: tuple[int, int]) -> tuple[float, float]:
    ny, nx = shape
    if side == "left":
        return x, y
    if side == "top":
        return nx - 1 - y, x
    if side == "right":
        return nx - 1 - x, ny - 1 - y
    return y, ny - 1 - x


def _coarse_axis(mask: np.ndarray, side: str):
    """Clamp point and unit axis direction (original image px) from mask column counts."""
    k = _SIDES.index(side)
    m = np.rot90(mask, k)
    nyr, nxr = m.shape
    cnt = m.sum(axis=0).astype(float)
    cols = np.nonzero(cnt)[0]
    x_max = int(cols.max())
    c_left = float(np.median(cnt[:3]))
    drop = np.nonzero(cnt < 0.5 * c_left)[0]
    if drop.size == 0 or drop[0] >= x_max - 5:
        raise FeatureNotFoundError("no lever found sticking out of the chip in the top view")
    x_chip = int(drop[0])
    w_lever = float(np.median(cnt[x_chip: x_max + 1][cnt[x_chip: x_max + 1] > 0]))
    if w_lever > 0.6 * c_left:
        raise FeatureNotFoundError(
            "cannot tell the chip from the lever in the top view: the object at the "
            f"{side} border is not much wider than the lever (chip {c_left:.0f} px, lever {w_lever:.0f} px)"
        )
    lo = x_chip + int(max(5, 0.5 * w_lever))
    hi = x_chip + int(0.7 * (x_max - x_chip))
    xs, ys = [], []
    for x in range(lo, max(lo + 2, hi)):
        rows = np.nonzero(m[:, x])[0]
        if rows.size:
            xs.append(x)
            ys.append(rows.mean())
    if len(xs) < 5:
        raise FeatureNotFoundError("the lever in the top view is too short to measure")
    slope, icpt = np.polyfit(xs, ys, 1)
    d = np.array([1.0, slope]) / math.hypot(1.0, slope)
    p0 = np.array([x_chip, slope * x_chip + icpt])
    ox, oy = _from_chip_left(p0[0], p0[1], side, mask.shape)
    dx, dy = _from_chip_left_vec(d[0], d[1], side)
    return np.array([ox, oy]), np.array([dx, dy]), w_lever


class _Frame:
    """Lever frame: u along ``d`` from ``p0``, v along the left-hand normal."""

    def __init__(self, p0: np.ndarray, d: np.ndarray):
        self.p0 = np.asarray(p0, float)
        self.d = np.asarray(d, float) / np.linalg.norm(d)
        self.n = np.array([-self.d[1], self.d[0]])

    def uv(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.atleast_2d(pts) - self.p0
        return q @ self.d, q @ self.n

    def xy(self, u: float, v: float) -> np.ndarray:
        return self.p0 + u * self.d + v * self.n


def _segment_ends(edge: Edge, pts: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    t = (pts - edge.point) @ edge.direction
    a = edge.point + t.min() * edge.direction
    b = edge.point + t.max() * edge.direction
    return (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))


def _check_border(seg: Segmentation, frame: _Frame, u_from: float, u_end: float, h: float) -> None:
    m = seg.mask
    ny, nx = m.shape
    border = np.zeros_like(m)
    border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
    yy, xx = np.nonzero(m & border)
    if yy.size == 0:
        return
    u, v = frame.uv(np.column_stack([xx, yy]).astype(float))
    lever = (u > u_from) & (np.abs(v) < 3.0 * h)
    if not lever.any():
        return
    if (u[lever] > u_end - 2.0 * h).all():
        raise LeverCutOffError(
            "the free end of the lever touches the image border, so the lever is cut off and its "
            "length and tip position cannot be measured; image it with the free end inside the frame"
        )
    raise LeverCutOffError(
        "a side edge of the lever touches the image border, so its width cannot be measured; "
        "centre the lever in the frame"
    )


def measure_top_view(
    image: SEMImage,
    *,
    apex_px: tuple[float, float] | None = None,
    smooth_px: float = 1.0,
) -> TopView:
    """Measure L, w, end shape and (if the tip is visible) Δx from a top view.

    ``apex_px = (x, y)`` overrides the automatic tip-apex detection (e.g. for an asymmetric tip
    whose apex is not at the centre of its footprint).
    """
    scale = image.require_scale()
    seg = segment(image.data, smooth_px=smooth_px)
    side = _chip_side(seg.mask)
    p0, d, w_coarse = _coarse_axis(seg.mask, side)
    frame = _Frame(p0, d)
    # contour level half-way between the background and the lever (not the chip) interior
    ny, nx = seg.mask.shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    uu = (xx - p0[0]) * d[0] + (yy - p0[1]) * d[1]
    vv = -(xx - p0[0]) * d[1] + (yy - p0[1]) * d[0]
    # The step height is taken from the bright rim SEM edges show (90th percentile of the lever's
    # inner boundary band) so the half-level contour sits on the edge's steep flank.
    from scipy.ndimage import binary_erosion

    rim = seg.mask & ~binary_erosion(seg.mask, iterations=4) & (uu > 2.0 * w_coarse) & (np.abs(vv) < 0.8 * w_coarse)
    lever_level = float(np.percentile(seg.smooth[rim], 90)) if rim.sum() > 20 else seg.object_level
    pts = seg.outline(level=0.5 * (seg.background_level + lever_level))
    u, v = frame.uv(pts)
    h = 0.5 * w_coarse
    inlever = np.abs(v) < 1.5 * h
    if not inlever.any():
        raise FeatureNotFoundError("no lever outline found in the top view")
    u_end0 = float(u[inlever].max())
    length0 = u_end0
    _check_border(seg, frame, max(2.0 * h, 10.0), u_end0, h)

    # lateral edges -> axis and width (two passes: refine the frame)
    notes: list[str] = []
    floor = EDGE_FLOOR_PX
    for _ in range(2):
        u_a = max(1.5 * h, 10.0)
        u_b = u_end0 - max(2.5 * h, 0.12 * length0)
        if u_b - u_a < 4.0 * h:
            u_b = u_end0 - 1.0 * h
        sel = (u > u_a) & (u < u_b)
        upper = sel & (v > 0.5 * h) & (v < 1.5 * h)
        lower = sel & (v < -0.5 * h) & (v > -1.5 * h)
        e_up = fit_edge(pts[upper], "upper lateral edge of the lever", floor_px=floor)
        e_lo = fit_edge(pts[lower], "lower lateral edge of the lever", floor_px=floor)
        sigma_edge = 0.5 * (edge_sigma_px(seg.flat, e_up, pts[upper][::4]) + edge_sigma_px(seg.flat, e_lo, pts[lower][::4]))
        floor = edge_floor_px(sigma_edge)
        dd = e_up.direction + e_lo.direction
        dd /= np.linalg.norm(dd)
        if np.dot(dd, frame.d) < 0:
            dd = -dd
        # centre line: half-way between the two edges
        mid = 0.5 * (e_up.point + e_lo.point)
        mid = mid + ((e_lo.point - mid) @ np.array([-dd[1], dd[0]]) + (e_up.point - mid) @ np.array([-dd[1], dd[0]])) * 0.5 * np.array([-dd[1], dd[0]])
        # keep origin near the coarse clamp point: project it onto the new centre line
        t = (frame.p0 - mid) @ dd
        frame = _Frame(mid + t * dd, dd)
        u, v = frame.uv(pts)
        h = 0.5 * abs(float(frame.uv(e_up.point)[1][0] - frame.uv(e_lo.point)[1][0]))
    width_px = 0.5 * (abs(float(e_lo.distance(e_up.point)[0])) + abs(float(e_up.distance(e_lo.point)[0])))
    width = Measurement.from_px(width_px, hypot_px(e_up.error_px, e_lo.error_px), scale)
    if abs(math.degrees(math.acos(min(1.0, abs(float(e_up.direction @ e_lo.direction)))))) > 2.0:
        notes.append("the lever's lateral edges are not parallel (> 2°); width is their mean separation")
        warnings.warn(f"{image.path or 'top view'}: lateral lever edges are not parallel; the width is a mean", SEMWarning, stacklevel=2)

    # chip edge -> clamp
    # chip edge: first next to the lever (where an oblique chip edge barely moves), then along it
    beside = np.abs(v) > h + max(4.0, 0.3 * h)
    near = beside & (np.abs(v) < 3.0 * h) & (np.abs(u) < u_a)
    e_near = fit_edge(pts[near], "chip edge (clamp) next to the lever", floor_px=floor)
    chip_sel = beside & (np.abs(v) < h + max(8.0 * h, 100.0)) & (np.abs(e_near.distance(pts)) < max(4.0, 4.0 * e_near.scatter_px))
    e_chip = fit_edge(pts[chip_sel], "chip edge (clamp) next to the lever", floor_px=floor)
    cu, cv = frame.uv(pts[chip_sel])
    inl = np.abs(e_chip.distance(pts[chip_sel])) < 3 * max(e_chip.scatter_px, 0.5)
    if not ((cv[inl] > 0).sum() > 5 and (cv[inl] < 0).sum() > 5):
        notes.append("the chip edge is visible on one side of the lever only")
    axis_edge = Edge(frame.p0, frame.d, 0.0, 0, 0.0)
    clamp_xy = e_chip.intersect(axis_edge)
    u_clamp = float(frame.uv(clamp_xy)[0][0])
    chip_angle = math.degrees(math.acos(min(1.0, abs(float(e_chip.direction @ frame.d)))))
    if chip_angle < 70.0:
        notes.append(f"the chip edge is {chip_angle:.0f}° from the lever axis (not perpendicular)")
        warnings.warn(
            f"{image.path or 'top view'}: the chip edge meets the lever at {chip_angle:.0f}°, not ~90°; "
            "check the clamp position in the overlay", SEMWarning, stacklevel=2)

    # free end: its shape chosen by comparing fits of the width profile, its edges then fitted on
    # the outline inside the windows that fit sets (see nullspot.sem.free_end)
    inl = np.abs(v) < 1.5 * h
    end_fit = _fit_free_end(seg, frame, width_px, h, u_a, float(u[inl].max()), sigma_edge)
    end_shape = end_fit.shape
    end_edges: list[Edge] = []
    flank_pts: list[np.ndarray] = []
    blur_pad = 1.0 + 2.0 * sigma_edge
    u_t = end_fit.u_end - end_fit.taper_px
    if end_fit.flat:
        half_face = 0.5 * (end_fit.end_width_px if end_shape == "trapezoid" else width_px)
        fsel = inl & (np.abs(u - end_fit.u_end) < 3.0 + blur_pad) & (np.abs(v) < max(half_face - blur_pad, 2.0))
        e_end = fit_edge(pts[fsel], "free end face of the lever", floor_px=floor)
        if abs(float(e_end.direction @ frame.d)) > math.sin(math.radians(20.0)):
            raise FeatureNotFoundError("the free end face found in the top view is not across the lever "
                                       f"({math.degrees(math.acos(min(1.0, abs(float(e_end.direction @ frame.n))))):.0f}° "
                                       "from perpendicular); the end is not resolved")
        end_edges.append(e_end)
        flank_pts.append(pts[fsel])
        end_xy = e_end.intersect(axis_edge)
        u_end = float(frame.uv(end_xy)[0][0])
        end_err = e_end.error_px
    else:
        fl = inl & (u > u_t + blur_pad) & (u < end_fit.u_end - 2.0 * blur_pad)
        f_up = fit_edge(pts[fl & (v > 0)], "upper flank of the pointed free end", floor_px=floor)
        f_lo = fit_edge(pts[fl & (v < 0)], "lower flank of the pointed free end", floor_px=floor)
        end_xy = f_up.intersect(f_lo)
        u_end = float(frame.uv(end_xy)[0][0])
        end_err = hypot_px(f_up.error_px, f_lo.error_px)
        end_edges += [f_up, f_lo]
        flank_pts += [pts[fl & (v > 0)], pts[fl & (v < 0)]]
    if end_fit.model_spread_px > 0:
        end_err = hypot_px(end_err, end_fit.model_spread_px)
        msg = (f"the free end's shape is not decided by the image (flat vs pointed within ΔBIC "
               f"{DECISIVE_BIC:g}); L includes the {end_fit.model_spread_px * scale:.2f} µm difference of the two models")
        notes.append(msg)
        warnings.warn(f"{image.path or 'top view'}: {msg}", SEMWarning, stacklevel=2)
    # the edge fit and the width profile must have found the same end
    gap = abs(u_end - end_fit.u_end)
    allowed = 2.0 + 3.0 * hypot_px(end_err, end_fit.u_end_error)
    if gap > allowed:
        raise FeatureNotFoundError(
            f"the free end of the lever is not resolved in the top view: its edge fit and its width profile "
            f"place it {gap:.1f} px apart (allowed {allowed:.1f} px at this noise level); image it with a "
            "longer dwell time or a higher beam current")
    taper_len_px = 0.0
    end_w_px = width_px
    if end_shape == "triangle":
        end_w_px = 0.0
        ut = [float(frame.uv(end_edges[0].intersect(e_up))[0][0]), float(frame.uv(end_edges[1].intersect(e_lo))[0][0])]
        taper_len_px = u_end - float(np.mean(ut))
    elif end_shape == "trapezoid":
        # flat-face width from the corners of the face with the two flanks (blur rounds corners)
        fl = inl & (u > u_t + blur_pad) & (u < u_end - blur_pad) & (np.abs(v) > 0.5 * end_fit.end_width_px + blur_pad)
        end_w_px, taper_len_px = end_fit.end_width_px, end_fit.taper_px
        try:
            f_up = fit_edge(pts[fl & (v > 0)], "upper cut corner of the free end", floor_px=floor)
            f_lo = fit_edge(pts[fl & (v < 0)], "lower cut corner of the free end", floor_px=floor)
            c1, c2 = f_up.intersect(end_edges[0]), f_lo.intersect(end_edges[0])
            end_w_px = float(np.linalg.norm(c1 - c2))
            end_edges += [f_up, f_lo]
            flank_pts += [pts[fl & (v > 0)], pts[fl & (v < 0)]]
            # taper start: where the flanks meet the lateral edges
            ut = [float(frame.uv(f_up.intersect(e_up))[0][0]), float(frame.uv(f_lo.intersect(e_lo))[0][0])]
            taper_len_px = u_end - float(np.mean(ut))
        except FeatureNotFoundError:
            notes.append("cut corners of the free end taken from its width profile (too few outline points)")
    length = Measurement.from_px(u_end - u_clamp, hypot_px(end_err, e_chip.error_px), scale)
    end_width = Measurement.from_px(end_w_px, math.sqrt(2.0) * floor if end_shape != "rectangle" else width.error_px, scale)
    end_taper = Measurement.from_px(taper_len_px, hypot_px(end_err, floor) if end_shape != "rectangle" else 0.0, scale)

    # tip apex
    apex_xy: np.ndarray | None = None
    tip_contour = None
    if apex_px is not None:
        apex_xy = np.asarray(apex_px, float)
        apex_err = APEX_ERROR_PX
        apex_from = "user"
        notes.append("tip apex position given by the user")
    else:
        apex_xy, tip_contour, apex_stat = _find_tip(seg, frame, u_clamp, u_end, h, scale)
        apex_err = hypot_px(APEX_ERROR_PX, floor, apex_stat or 0.0)
        apex_from = "footprint"
    if apex_xy is not None:
        ua, va = frame.uv(apex_xy)
        setback = Measurement.from_px(u_end - float(ua[0]), hypot_px(end_err, apex_err), scale)
        lateral = Measurement.from_px(float(va[0]), apex_err, scale)
        if not (0.0 < setback.value < length.value):
            raise FeatureNotFoundError(
                f"the tip apex found at ({apex_xy[0]:.0f}, {apex_xy[1]:.0f}) px is not on the lever")
    else:
        setback = lateral = None
        notes.append("tip not visible in the top view (Δx not measured here)")
        warnings.warn(
            f"{image.path or 'top view'}: no tip visible in the top view (lever imaged from the back "
            "side?); the tip setback Δx is not measured from it — give a side view, an image of the "
            "tip side, or the apex position", TipNotVisibleWarning, stacklevel=2)

    rot = math.degrees(math.atan2(frame.d[1], frame.d[0]))
    features = dict(
        outline=pts[::3],
        lateral_edges=[_segment_ends(e_up, pts[upper]), _segment_ends(e_lo, pts[lower])],
        chip_edge=_segment_ends(e_chip, pts[chip_sel][inl if len(inl) == chip_sel.sum() else slice(None)]),
        end_edges=[_segment_ends(e, p) for e, p in zip(end_edges, flank_pts)],
        clamp_px=tuple(map(float, clamp_xy)),
        free_end_px=tuple(map(float, frame.xy(u_end, 0.0))),
        apex_px=None if apex_xy is None else tuple(map(float, apex_xy)),
        apex_on_axis_px=None if apex_xy is None else tuple(map(float, frame.xy(float(frame.uv(apex_xy)[0][0]), 0.0))),
        tip_contour=tip_contour,
        axis_dir=tuple(map(float, frame.d)),
        normal_dir=tuple(map(float, frame.n)),
        half_width_px=float(0.5 * width_px),
        edge_sigma_px=float(sigma_edge),
        edge_errors_px=dict(upper=e_up.error_px, lower=e_lo.error_px, chip=e_chip.error_px, end=end_err),
        end_bic=dict(end_fit.bic),
        end_profile_noise=end_fit.noise,
    )
    top = TopView(
        length=length, width=width, tip_setback=setback, end_shape=end_shape, end_width=end_width,
        end_taper_length=end_taper, tip_lateral_offset=lateral, rotation_deg=rot, chip_side=side,
        scale_um_per_px=scale, scale_source=image.scale_source, features=features, notes=tuple(notes),
        apex_from=apex_from,
    )
    check_top_view(top, seg.mask.shape)
    return top


def _fit_free_end(seg: Segmentation, frame: "_Frame", width_px: float, h: float, u_from: float, u_outline_end: float,
                  blur_px: float):
    """The free end's model and position from the width profile (:func:`nullspot.sem.free_end.fit_end`)."""
    from scipy.ndimage import map_coordinates

    from .free_end import fit_end, width_profile

    # the lever's level in the flattened image: the median over its middle
    us = np.linspace(u_from, u_from + 0.5 * (u_outline_end - u_from), 60)
    vs = np.linspace(-0.5 * h, 0.5 * h, 15)
    U, V = np.meshgrid(us, vs)
    xy = frame.p0[:, None] + np.outer(frame.d, U.ravel()) + np.outer(frame.n, V.ravel())
    level = float(np.median(map_coordinates(seg.flat, [xy[1], xy[0]], order=0, mode="nearest")))
    lo = max(u_from, u_outline_end - max(3.0 * width_px, 60.0))
    hi = u_outline_end + 6.0 * blur_px + 12.0
    uc, A = width_profile(seg.flat, frame.p0, frame.d, 0.5 * width_px, (lo, hi), seg.background_level, level, blur_px)
    # first guess of the end: where the smoothed profile falls below half-way from the lever to the offset
    As = np.convolve(A, np.ones(3) / 3.0, mode="same")
    far, off = float(np.median(A[: max(5, A.size // 5)])), float(np.median(A[-5:]))
    above = np.nonzero(As > off + 0.5 * (far - off))[0]
    guess = float(uc[above[-1]]) if above.size else u_outline_end
    return fit_end(uc, A, width_px, guess, blur_px)


def _find_tip(seg: Segmentation, frame: _Frame, u_clamp: float, u_end: float, h: float, scale: float):
    """(centroid of the bright tip footprint inside the lever, its outline, a statistical error in px), or
    (None, None, None)."""
    from scipy import ndimage as ndi
    from skimage.measure import find_contours
    from scipy.ndimage import binary_erosion
    from skimage.morphology import disk

    ny, nx = seg.mask.shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    q0 = np.stack([xx - frame.p0[0], yy - frame.p0[1]], axis=-1)
    u = q0 @ frame.d
    v = q0 @ frame.n
    margin = max(3.0, 0.12 * h)
    interior = binary_erosion(seg.mask, structure=disk(3)) & (u > u_clamp + 2 * h) & (u < u_end - margin) & (np.abs(v) < h - margin)
    if interior.sum() < 50:
        return None, None, None
    # the footprint is ≥ 1 µm across: smooth over ~0.3 µm (≥ 2 px) so shot noise does not hide it
    from skimage.filters import gaussian

    img = gaussian(seg.flat, max(2.0, 0.3 / scale))
    vals = img[interior]
    lev = float(np.median(vals))
    sig = float(1.4826 * np.median(np.abs(vals - lev)))
    contrast = seg.object_level - seg.background_level
    thr = lev + max(6.0 * sig, 0.15 * contrast)
    cand = interior & (img > thr)
    labels, n = ndi.label(cand)
    if n == 0:
        return None, None, None
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    best = int(np.argmax(sizes))
    min_area = max(12.0, math.pi * (1.0 / scale) ** 2)  # footprint of at least 1 µm radius
    if sizes[best] < min_area:
        return None, None, None
    blob = labels == best
    # second pass: threshold half-way to the dimmest facets, so unequal facet brightness does
    # not pull the centroid toward the bright side
    tip_lo = float(np.percentile(img[blob], 20))
    cand = interior & (img > lev + 0.5 * (tip_lo - lev))
    labels, n = ndi.label(cand)
    best = int(np.bincount(labels[blob]).argmax())
    blob = ndi.binary_fill_holes(labels == best)
    cy, cx = ndi.center_of_mass(blob)
    # noise-level-dependent localisation: the spread of the centroid over thresholds a third and
    # two thirds of the way to the dimmest facets (a noisy outline moves with the threshold)
    spread = []
    for frac in (1.0 / 3.0, 2.0 / 3.0):
        lab, _ = ndi.label(interior & (img > lev + frac * (tip_lo - lev)))
        k = int(np.bincount(lab[blob]).argmax())
        if k > 0:
            spread.append(ndi.center_of_mass(ndi.binary_fill_holes(lab == k)))
    stat = float(np.hypot(*(np.array(spread[0]) - np.array(spread[1])))) if len(spread) == 2 else 1.0
    cont = find_contours(blob.astype(float), 0.5)
    tip_contour = max(cont, key=len)[:, ::-1] if cont else None
    return np.array([cx, cy]), tip_contour, stat
