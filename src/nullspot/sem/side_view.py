"""Side view of the lever's free end: tip height H, cone half-angle, apex position, thickness.

The lever appears as a thin band with the tip hanging from one face near the free end. In the
lever frame (u along the band toward the free end, v across it toward the tip):

- the band's two faces are straight-edge fits away from the tip → thickness t and the underside
  (the face the tip stands on);
- the tip's two flanks (between 20 % and 80 % of its depth) are fitted as lines; their
  intersection is the apex — robust to the rounding blur gives a sharp apex — and half the
  angle between them is the cone half-angle; H is the apex's distance from the underside;
- the free end face gives Δx = free end − apex along the lever, independently of the top view.

The mounting tilt is not visible in an SEM image of a loose probe: it is taken from the base probe
or given by the user (``--tilt-deg``). The view is assumed to be perpendicular to the lever's side
face (no foreshortening).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .edges import EDGE_FLOOR_PX, Edge, edge_floor_px, edge_sigma_px, fit_edge
from .errors import FeatureNotFoundError, LeverCutOffError, SEMWarning
from .images import SEMImage
from .measurement import Measurement, hypot_px
from .sanity import check_side_view
from .segment import segment
from .top_view import _Frame, _segment_ends

#: Thinnest band (px) whose two faces can be fitted separately.
MIN_THICKNESS_PX = 4.0


@dataclass(frozen=True)
class SideView:
    """Result of :func:`measure_side_view` (µm / degrees with errors)."""

    tip_height: Measurement
    tip_half_angle: Measurement  #: half the opening angle between the two flanks, deg
    tip_axis_tilt: Measurement  #: angle of the base-centre → apex axis from the lever normal (apex toward the free end > 0), deg
    tip_setback: Measurement  #: free end − apex along the lever
    tip_base_offset: Measurement  #: apex − centre of the tip's base along the lever (> 0: apex nearer the free end)
    thickness: Measurement | None  #: None when the band is thinner than MIN_THICKNESS_PX
    rotation_deg: float
    scale_um_per_px: float
    scale_source: str | None
    features: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    notes: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """Tip height, half-angle, axis tilt, set-back and thickness with uncertainties, flat keys."""
        out: dict[str, Any] = {}
        out.update(self.tip_height.as_dict("tip_height"))
        out.update(self.tip_half_angle.as_dict("tip_half_angle"))
        out.update(self.tip_axis_tilt.as_dict("tip_axis_tilt"))
        out.update(self.tip_setback.as_dict("tip_setback"))
        out.update(self.tip_base_offset.as_dict("tip_base_offset"))
        if self.thickness is not None:
            out.update(self.thickness.as_dict("thickness"))
        out["rotation_deg"] = round(self.rotation_deg, 4)
        out["scale_um_per_px"] = self.scale_um_per_px
        out["scale_source"] = self.scale_source
        out["notes"] = list(self.notes)
        return out


def _touches_border(mask: np.ndarray, region: np.ndarray) -> bool:
    m = mask & region
    return bool(m[0, :].any() or m[-1, :].any() or m[:, 0].any() or m[:, -1].any())


def measure_side_view(image: SEMImage, *, smooth_px: float = 1.0) -> SideView:
    """Measure H, the tip half-angle, apex position, Δx and (if resolved) thickness."""
    from scipy.ndimage import binary_erosion

    scale = image.require_scale()
    seg = segment(image.data, smooth_px=smooth_px)
    ny, nx = seg.mask.shape
    yy, xx = np.nonzero(seg.mask)
    P = np.column_stack([xx, yy]).astype(float)
    c = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P[:: max(1, len(P) // 20000)] - c, full_matrices=False)
    frame = _Frame(c, vt[0])
    u, v = frame.uv(P)
    # per-column band: thickness and centre (median over columns is the band, not the tip)
    ub = np.round(u).astype(int)
    order = np.argsort(ub)
    ub_s, v_s = ub[order], v[order]
    cols, start = np.unique(ub_s, return_index=True)
    counts = np.diff(np.append(start, len(ub_s)))
    centres = np.add.reduceat(v_s, start) / counts
    t0 = float(np.median(counts))
    v_band = float(np.median(centres))
    far = np.abs(v - v_band) > 1.5 * t0 + 2.0
    if far.sum() < 10:
        raise FeatureNotFoundError(
            "no tip found protruding from the lever in the side view; the tip must be in the "
            "image, seen from the side (check the image shows the tip, not only the lever)")
    sgn = 1.0 if np.sum(v[far] > v_band) >= np.sum(v[far] < v_band) else -1.0
    u_tip0 = float(np.median(u[far]))
    band_u = u[~far]
    ends = (float(band_u.min()), float(band_u.max()))
    dsgn = 1.0 if abs(ends[1] - u_tip0) < abs(ends[0] - u_tip0) else -1.0
    # frame: u toward the free end, v toward the tip, origin on the band centre line
    d = frame.d * dsgn
    n = np.array([-d[1], d[0]])
    nsgn = sgn * (1.0 if np.dot(n, frame.n) > 0 else -1.0)
    frame = _Frame(c + v_band * frame.n, d)
    if nsgn < 0:  # make +v point to the tip: mirror the normal
        frame.n = -frame.n
    u, v = frame.uv(P)
    tipreg = np.zeros_like(seg.mask)
    tipreg[yy, xx] = v > 1.5 * t0 + 2.0
    if _touches_border(seg.mask, tipreg):
        raise LeverCutOffError("the tip touches the image border in the side view, so its height "
                               "cannot be measured; image the whole tip")
    u_end0 = float(u[np.abs(v) < t0].max())
    endreg = np.zeros_like(seg.mask)
    endreg[yy, xx] = u > u_end0 - 3.0
    if _touches_border(seg.mask, endreg):
        raise LeverCutOffError("the free end of the lever touches the image border in the side view; "
                               "image the free end inside the frame")

    rim = seg.mask & ~binary_erosion(seg.mask, iterations=3)
    level = 0.5 * (seg.background_level + float(np.percentile(seg.smooth[rim & ~tipreg], 90)))
    pts = seg.outline(level=level)
    # the tip is often brighter than the lever: its flanks get their own half-level contour
    tip_level = 0.5 * (seg.background_level + float(np.percentile(seg.smooth[rim & tipreg], 90)))
    tip_pts = seg.outline(level=tip_level)
    u, v = frame.uv(pts)
    depth0 = float(v.max())
    tipu = u[v > 1.5 * t0 + 2.0]
    tip_lo, tip_hi = float(tipu.min()), float(tipu.max())
    margin = max(3.0 * t0, 10.0)
    band_sel = ((u < tip_lo - margin) | ((u > tip_hi + margin) & (u < u_end0 - 2 * t0))) & (u > float(u.min()) + 3)
    notes: list[str] = []
    floor = EDGE_FLOOR_PX
    top = band_sel & (v < 0) & (v > -t0)
    under = band_sel & (v > 0) & (v < t0)
    for _ in range(2):
        e_under = fit_edge(pts[under], "underside of the lever (side view)", floor_px=floor)
        sig = edge_sigma_px(seg.flat, e_under, pts[under][::4], half_len=max(2.0, min(8.0, 0.45 * t0)))
        floor = edge_floor_px(sig)
    thickness = None
    e_top = None
    if t0 >= MIN_THICKNESS_PX:
        e_top = fit_edge(pts[top], "top face of the lever (side view)", floor_px=floor)
        t_px = 0.5 * (abs(float(e_top.distance(e_under.point)[0])) + abs(float(e_under.distance(e_top.point)[0])))
        thickness = Measurement.from_px(t_px, hypot_px(e_top.error_px, e_under.error_px), scale)
    else:
        notes.append(f"lever thickness not resolved ({t0:.1f} px < {MIN_THICKNESS_PX:g} px)")
        warnings.warn(f"{image.path or 'side view'}: lever thickness is not resolved at this "
                      "magnification", SEMWarning, stacklevel=2)
    # re-anchor the frame on the underside line
    dd = e_under.direction if np.dot(e_under.direction, frame.d) > 0 else -e_under.direction
    nvec = frame.n
    origin = e_under.point + float((frame.p0 - e_under.point) @ dd) * dd  # keeps u nearly unchanged
    frame = _Frame(origin, dd)
    if np.dot(frame.n, nvec) < 0:
        frame.n = -frame.n
    # tip flanks
    u, v = frame.uv(tip_pts)
    tipsel = (u > tip_lo - 2) & (u < tip_hi + 2)
    D = float(v[tipsel].max())
    u_deep = float(np.median(u[tipsel & (v > D - 2.0)]))
    fl = tipsel & (v > 0.2 * D) & (v < 0.8 * D)
    f1 = fit_edge(tip_pts[fl & (u < u_deep)], "tip flank facing the clamp (side view)", floor_px=floor)
    f2 = fit_edge(tip_pts[fl & (u > u_deep)], "tip flank facing the free end (side view)", floor_px=floor)
    apex = f1.intersect(f2)
    ua, va = frame.uv(apex)
    ua, va = float(ua[0]), float(va[0])
    a1 = math.atan2(float(f1.direction @ frame.n), float(f1.direction @ frame.d))
    a2 = math.atan2(float(f2.direction @ frame.n), float(f2.direction @ frame.d))
    # directions pointing from the base toward the apex (+v)
    dirs = []
    for f in (f1, f2):
        dv = f.direction if float(f.direction @ frame.n) > 0 else -f.direction
        dirs.append(dv)
    opening = math.acos(max(-1.0, min(1.0, float(dirs[0] @ dirs[1]))))
    half = 0.5 * opening
    along = hypot_px(f1.error_px, f2.error_px) / (2.0 * max(math.sin(half), 0.05))
    across = hypot_px(f1.error_px, f2.error_px) / (2.0 * max(math.cos(half), 0.05))
    H = Measurement.from_px(va, hypot_px(along, e_under.error_px), scale)
    flank_len = [float(np.ptp((tip_pts[fl & s] - f.point) @ f.direction)) for f, s in ((f1, u < u_deep), (f2, u > u_deep))]
    flank_pts = [tip_pts[fl & (u < u_deep)], tip_pts[fl & (u > u_deep)]]
    u, v = frame.uv(pts)
    ang_err = math.degrees(0.5 * math.hypot(*(math.sqrt(12.0) * f.error_px / max(L, 1.0) for f, L in zip((f1, f2), flank_len))))
    half_angle = Measurement(math.degrees(half), ang_err, None, "deg")
    if va <= 0 or va < 1.5 * t0:
        raise FeatureNotFoundError("the side view shows no tip deeper than the lever is thick")
    # free end face
    face = (u > u_end0 - 3.0) & (v < -0.2 * t0) & (v > -0.8 * t0) if t0 >= MIN_THICKNESS_PX else np.zeros(len(u), bool)
    if face.sum() >= 8:
        e_end = fit_edge(pts[face], "free end face (side view)", floor_px=floor)
        end_xy = e_end.intersect(Edge(frame.p0, frame.d, 0, 0, 0))
        u_end = float(frame.uv(end_xy)[0][0])
        end_err = e_end.error_px
        end_seg = _segment_ends(e_end, pts[face])
    else:
        near = np.abs(v + 0.5 * t0) < t0
        u_end = float(u[near].max())
        end_err = max(1.0, floor)
        end_seg = None
    setback = Measurement.from_px(u_end - ua, hypot_px(end_err, across), scale)
    # where the flanks meet the underside: the tip's base, whose centre the top view sees
    under_line = Edge(frame.p0, frame.d, 0, 0, 0)
    base_u = [float(frame.uv(f.intersect(under_line))[0][0]) for f in (f1, f2)]
    base_err = hypot_px(*(f.error_px / max(abs(float(f.direction @ frame.n)), 0.2) for f in (f1, f2))) / 2.0
    base_offset = Measurement.from_px(ua - 0.5 * sum(base_u), hypot_px(along * math.tan(half), base_err, e_under.error_px),
                                      scale)
    # the tip's axis: base centre → apex (for a sheared/rotated tip, not the flanks' bisector)
    tilt = Measurement(math.degrees(math.atan2(base_offset.value, H.value)),
                       math.degrees(base_offset.error / max(H.value, 1e-9)), None, "deg")
    if setback.value < 0:
        notes.append("the apex is beyond the free end in the side view")
    rot = math.degrees(math.atan2(frame.d[1], frame.d[0]))
    features = dict(
        outline=pts[::2],
        underside=_segment_ends(e_under, pts[under]),
        top_face=None if e_top is None else _segment_ends(e_top, pts[top]),
        flanks=[_segment_ends(f1, np.vstack([flank_pts[0], apex[None]])),
                _segment_ends(f2, np.vstack([flank_pts[1], apex[None]]))],
        end_face=end_seg,
        apex_px=tuple(map(float, apex)),
        apex_foot_px=tuple(map(float, frame.xy(ua, 0.0))),
        free_end_px=tuple(map(float, frame.xy(u_end, 0.0))),
        free_end_on_apex_level_px=tuple(map(float, frame.xy(u_end, va))),
        axis_dir=tuple(map(float, frame.d)),
        normal_dir=tuple(map(float, frame.n)),
        edge_sigma_px=float(sig),
    )
    del a1, a2
    side = SideView(
        tip_height=H, tip_half_angle=half_angle, tip_axis_tilt=tilt, tip_setback=setback, tip_base_offset=base_offset,
        thickness=thickness, rotation_deg=rot, scale_um_per_px=scale, scale_source=image.scale_source,
        features=features, notes=tuple(notes),
    )
    check_side_view(side, seg.mask.shape)
    return side
