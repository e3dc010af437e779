"""Overlay PNG: the SEM image(s) with detected edges and the measured distances.

matplotlib is imported here only (lazily, Agg backend), so measuring needs no plotting stack.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

EDGE = "#ffd400"  # fitted edges
OUTLINE = "#00e5ff"  # sub-pixel outline
DIM = "#ff3b7f"  # dimension arrows
POINT = "#7CFC00"


def _line(ax, seg, **kw):
    (x0, y0), (x1, y1) = seg
    ax.plot([x0, x1], [y0, y1], **kw)


def _dim(ax, p, q, text, offset, color=DIM, fontsize=9):
    """Dimension arrow from p to q, drawn displaced by ``offset`` (px vector), with extension lines."""
    p, q, o = np.asarray(p, float), np.asarray(q, float), np.asarray(offset, float)
    a, b = p + o, q + o
    for s, e in ((p, a), (q, b)):
        ax.plot([s[0], e[0]], [s[1], e[1]], color=color, lw=0.8, ls=":")
    ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="<->", color=color, lw=1.4, shrinkA=0, shrinkB=0))
    m = 0.5 * (a + b) + 0.35 * o / max(np.linalg.norm(o), 1e-9) * 30
    ax.text(m[0], m[1], text, color="white", fontsize=fontsize, ha="center", va="center",
            bbox=dict(boxstyle="round,pad=0.25", fc=color, ec="none", alpha=0.85))


def _top_panel(ax, data, top):
    f = top.features
    ax.imshow(data, cmap="gray", interpolation="nearest")
    o = np.asarray(f["outline"])
    ax.plot(o[:, 0], o[:, 1], ".", ms=0.6, color=OUTLINE, alpha=0.6)
    for seg in f["lateral_edges"] + [f["chip_edge"]] + f["end_edges"]:
        _line(ax, seg, color=EDGE, lw=1.2)
    n = np.asarray(f["normal_dir"])
    d = np.asarray(f["axis_dir"])
    hw = f["half_width_px"]
    clamp, end = np.asarray(f["clamp_px"]), np.asarray(f["free_end_px"])
    ax.plot([clamp[0], end[0]], [clamp[1], end[1]], color=EDGE, lw=0.6, ls="--")
    ax.plot(*clamp, "o", color=POINT, ms=6, mec="k")
    ax.plot(*end, "s", color=POINT, ms=6, mec="k")
    # put the dimension lines on the side of the lever with more room in the image
    ny, nx = data.shape
    side = 1.0 if (clamp + n * 3 * hw)[1] < ny and (clamp + n * 3 * hw)[1] > 0 else -1.0
    _dim(ax, clamp, end, f"L = {top.length:.2f}", side * n * (hw + 0.12 * min(nx, ny)))
    x_w = clamp + d * 0.25 * np.linalg.norm(end - clamp)  # away from the L label at mid-length
    _dim(ax, x_w - n * hw, x_w + n * hw, f"w = {top.width:.2f}", d * 0.0 + d * 1e-6)
    if f["apex_px"] is not None:
        ax.plot(*f["apex_px"], "+", color=POINT, ms=14, mew=2)
        if f.get("tip_contour") is not None:
            tc = np.asarray(f["tip_contour"])
            ax.plot(tc[:, 0], tc[:, 1], color=POINT, lw=0.8)
        label = "Δx" if top.apex_from == "user" else "Δx (footprint centre)"
        _dim(ax, f["apex_on_axis_px"], end, f"{label} = {top.tip_setback:.2f}", -side * n * (hw + 0.06 * min(nx, ny)))
    else:
        ax.text(end[0], end[1] - side * 2 * hw, "tip not visible", color="white", fontsize=9, ha="center",
                bbox=dict(fc="k", alpha=0.6))
    ax.set_title(f"top view — {top.end_shape} end, lever at {top.rotation_deg:.2f}°, "
                 f"{top.scale_um_per_px:.4g} µm/px ({top.scale_source or 'given'})", fontsize=9)
    ax.set_axis_off()


def _side_panel(ax, data, side):
    f = side.features
    ax.imshow(data, cmap="gray", interpolation="nearest")
    o = np.asarray(f["outline"])
    ax.plot(o[:, 0], o[:, 1], ".", ms=0.6, color=OUTLINE, alpha=0.6)
    segs = [f["underside"]] + f["flanks"] + [s for s in (f["top_face"], f["end_face"]) if s is not None]
    for seg in segs:
        _line(ax, seg, color=EDGE, lw=1.2)
    apex, foot = np.asarray(f["apex_px"]), np.asarray(f["apex_foot_px"])
    end = np.asarray(f["free_end_px"])
    d, n = np.asarray(f["axis_dir"]), np.asarray(f["normal_dir"])
    ax.plot(*apex, "+", color=POINT, ms=14, mew=2)
    H_px = np.linalg.norm(apex - foot)
    _dim(ax, foot, apex, f"H = {side.tip_height:.2f}", -d * 0.9 * H_px)
    _dim(ax, apex, np.asarray(f["free_end_on_apex_level_px"]), f"Δx = {side.tip_setback:.2f}", n * 0.25 * H_px)
    t = f"half-angle {side.tip_half_angle:.1f}, axis tilt {side.tip_axis_tilt:.1f}"
    if side.thickness is not None:
        t += f"\nthickness {side.thickness:.2f}"
    ax.text(0.02, 0.03, t, transform=ax.transAxes, color="white", fontsize=9, va="bottom",
            bbox=dict(fc="k", alpha=0.6))
    ax.set_title(f"side view — {side.scale_um_per_px:.4g} µm/px ({side.scale_source or 'given'})", fontsize=9)
    ax.set_axis_off()


def write_overlay(path: str | Path, top_image: Any, top: Any, side_image: Any = None, side: Any = None,
                  summary: str | None = None, dpi: int = 130) -> Path:
    """Write a PNG with one panel per view (and an optional text summary below)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    panels = 2 if side is not None else 1
    ratio = top_image.data.shape[1] / top_image.data.shape[0]
    fig, axes = plt.subplots(1, panels, figsize=(6.2 * panels * max(1.0, ratio / 1.33) ** 0.5, 5.4 if summary else 4.9))
    axes = np.atleast_1d(axes)
    _top_panel(axes[0], top_image.data, top)
    if side is not None:
        _side_panel(axes[1], side_image.data, side)
    if summary:
        fig.text(0.01, 0.01, summary, fontsize=8.5, family="monospace", va="bottom")
    fig.tight_layout(rect=(0, 0.08 if summary else 0, 1, 1))
    p = Path(path)
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    return p
