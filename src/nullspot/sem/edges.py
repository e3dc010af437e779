"""Straight edges fitted to sub-pixel outline points, with their localisation error.

An :class:`Edge` is a total-least-squares line through outline points, fitted with iterative
3σ (MAD) rejection so that streaks, dust and corners crossing the edge do not pull it. Its
localisation error (px) combines a systematic floor — how well the half-level contour marks the
physical edge of an SEM image, where edge brightening and beam spread leave the edge undefined:
0.5 px ⊕ 0.4 σ_blur, with σ_blur measured from the edge's own profile — with the statistical
error of the fitted offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import FeatureNotFoundError

#: Systematic edge-definition floor of one edge, px.
EDGE_FLOOR_PX = 0.5


@dataclass(frozen=True)
class Edge:
    point: np.ndarray  #: a point on the line (mean of the inliers), px
    direction: np.ndarray  #: unit direction
    scatter_px: float  #: robust σ of the inliers about the line
    n_points: int
    error_px: float  #: localisation error of the line (floor ⊕ statistical)

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.direction[1], self.direction[0]])

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance of points from the line along :attr:`normal`."""
        return (np.atleast_2d(pts) - self.point) @ self.normal

    def intersect(self, other: "Edge") -> np.ndarray:
        A = np.column_stack([self.direction, -other.direction])
        if abs(np.linalg.det(A)) < 1e-9:
            raise FeatureNotFoundError("two edges that should meet are parallel")
        t = np.linalg.solve(A, other.point - self.point)
        return self.point + t[0] * self.direction

    def angle(self) -> float:
        return math.atan2(self.direction[1], self.direction[0])


def edge_floor_px(edge_sigma_px: float) -> float:
    """Per-edge systematic error: 0.5 px ⊕ 0.4 σ of the edge's blur (where SEM edge brightening
    and beam spread make the contour's position relative to the physical edge uncertain)."""
    return math.hypot(EDGE_FLOOR_PX, 0.4 * edge_sigma_px)


def edge_sigma_px(image: np.ndarray, edge: "Edge", pts: np.ndarray, half_len: float = 8.0) -> float:
    """Blur σ of an edge (px): the 25–75 % rise distance of its mean profile across the edge / 1.349."""
    from scipy.ndimage import map_coordinates

    t = np.arange(-half_len, half_len + 0.01, 0.25)
    q = (pts - edge.point) @ edge.direction
    base = edge.point + np.outer(q, edge.direction)
    xy = base[:, None, :] + t[None, :, None] * edge.normal[None, None, :]
    prof = map_coordinates(image, [xy[..., 1].ravel(), xy[..., 0].ravel()], order=1, mode="nearest")
    prof = prof.reshape(len(pts), len(t)).mean(axis=0)
    if prof[0] > prof[-1]:
        prof, t = prof[::-1], -t[::-1]
    lo, hi = float(prof[: len(t) // 4].mean()), float(np.max(prof))
    if hi - lo <= 0:
        return 1.0
    def cross(f):
        i = int(np.argmax(prof >= lo + f * (hi - lo)))
        return float(t[i])
    return max(0.3, (cross(0.75) - cross(0.25)) / 1.349)


#: Largest robust scatter (px) of an edge's outline points about its line: beyond it the points do
#: not trace one straight edge (noise, or two edges mixed) and the edge counts as not resolved.
MAX_SCATTER_PX = 4.0


def fit_edge(pts: np.ndarray, what: str, min_points: int = 8, correlation_px: float = 3.0,
             floor_px: float = EDGE_FLOOR_PX) -> Edge:
    """Robust line through ``pts`` (N × 2, x/y in px); ``what`` names the edge in errors."""
    pts = np.asarray(pts, dtype=float)
    if len(pts) < min_points:
        raise FeatureNotFoundError(f"not enough outline points to locate the {what} ({len(pts)} found)")
    keep = np.ones(len(pts), bool)
    for _ in range(5):
        sel = pts[keep]
        c = sel.mean(axis=0)
        _, _, vt = np.linalg.svd(sel - c, full_matrices=False)
        d = vt[0]
        n = np.array([-d[1], d[0]])
        r = (pts - c) @ n
        sig = 1.4826 * np.median(np.abs(r[keep] - np.median(r[keep]))) + 1e-3
        new = np.abs(r - np.median(r[keep])) < max(3.0 * sig, 0.3)
        if new.sum() < min_points or np.array_equal(new, keep):
            break
        keep = new
    sel = pts[keep]
    c = sel.mean(axis=0)
    _, _, vt = np.linalg.svd(sel - c, full_matrices=False)
    d = vt[0]
    if d[0] < 0 or (abs(d[0]) < 1e-12 and d[1] < 0):
        d = -d
    n = np.array([-d[1], d[0]])
    r = (sel - c) @ n
    scatter = float(np.std(r))
    if scatter > MAX_SCATTER_PX:
        raise FeatureNotFoundError(f"the {what} is not resolved: its outline points scatter by {scatter:.1f} px "
                                   f"about a straight line (> {MAX_SCATTER_PX:g} px); the image is too noisy or the edge is "
                                   "not straight")
    extent = float(np.ptp((sel - c) @ d))
    n_eff = max(1.0, min(len(sel), extent / correlation_px))
    err = math.hypot(floor_px, scatter / math.sqrt(n_eff))
    return Edge(c, d, scatter, int(len(sel)), err)
