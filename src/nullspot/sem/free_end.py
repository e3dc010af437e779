"""The free end of the lever in the top view: which shape it has, chosen by comparing fits.

The lever's width profile A(u) near the free end — the number of pixels of the flattened image
brighter than half the lever's contrast in a band across the lever, per 1-px bin along the axis,
i.e. the local width in px — is noise-robust (each bin counts hundreds of pixels) and insensitive
to what is brighter than the lever (the tip footprint, edge brightening). Noise turns a count into
offset + gain × width, so every model has a free offset b. Three nested end models, each the true
outline convolved with the measured blur along u, are fitted by least squares:

- ``rectangle``: A = W for u < u_e (parameters W, u_e);
- ``triangle`` (pointed): W, narrowing linearly to 0 between u_t and u_e (W, u_t, u_e);
- ``trapezoid`` (flat end with cut corners): W narrowing linearly to W_e between u_t and u_e,
  then 0 (W, u_t, u_e, W_e).

The model is the one with the lowest Bayesian information criterion n ln(RSS/n) + k ln n (bins
are independent: the profile uses the unsmoothed image); a flat end is ``rectangle`` or
``trapezoid``. When the best flat and the best pointed model are less than :data:`DECISIVE_BIC`
apart, the data do not decide the end's shape and the difference of their end positions becomes
part of the end's uncertainty (:attr:`EndFit.model_spread_px`). The fitted u_e and taper then set the windows in which the end's edges are fitted
on the sub-pixel outline (:mod:`nullspot.sem.top_view`), and u_e is the check that the edge fit
found the same end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import FeatureNotFoundError

#: End models in order of their number of parameters.
END_MODELS = ("rectangle", "triangle", "trapezoid")
#: ΔBIC below which two models are not told apart ("strong evidence" starts at 10, Kass & Raftery 1995).
DECISIVE_BIC = 10.0


@dataclass(frozen=True)
class EndFit:
    """The chosen end model with its parameters (px along the lever axis) and every model's BIC."""

    shape: str
    u_end: float
    u_end_error: float  #: 1σ of u_e from the fit's covariance, scaled by its residuals
    taper_px: float  #: u_e − u_t (0 for a rectangle)
    end_width_px: float  #: W_e (0 for a triangle, W for a rectangle)
    width_px: float
    bic: dict
    noise: float  #: residual σ of the profile per bin, px of width
    #: |u_e| difference (px) to the best model of the other family (flat ↔ pointed) when the BIC does
    #: not decide between them (ΔBIC < :data:`DECISIVE_BIC`), else 0: a model uncertainty of u_e
    model_spread_px: float = 0.0

    @property
    def flat(self) -> bool:
        return self.shape != "triangle"


def width_profile(flat: np.ndarray, p0: np.ndarray, d: np.ndarray, half_width_px: float, u_range: tuple[float, float],
                  background: float, lever_level: float, blur_px: float) -> tuple[np.ndarray, np.ndarray]:
    """(u bin centres, A(u) in px) of the lever between ``u_range`` (lever frame of ``p0``, ``d``)."""
    ny, nx = flat.shape
    n = np.array([-d[1], d[0]])
    band = half_width_px + 3.0 * blur_px + 3.0
    lo, hi = u_range
    # the pixels of the band's bounding box only
    corners = np.array([p0 + a * d + b * n for a in (lo - 2, hi + 2) for b in (-band, band)])
    x0, y0 = np.floor(corners.min(axis=0)).astype(int)
    x1, y1 = np.ceil(corners.max(axis=0)).astype(int)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, nx - 1), min(y1, ny - 1)
    yy, xx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    q = np.stack([xx - p0[0], yy - p0[1]], axis=-1).astype(float)
    u, v = q @ d, q @ n
    sel = (np.abs(v) < band) & (u >= lo) & (u < hi)
    contrast = lever_level - background
    if not contrast > 0:
        raise FeatureNotFoundError("the lever is not brighter than the background near its free end")
    vals = ((flat[yy[sel], xx[sel]] - background) > 0.5 * contrast).astype(float)
    edges = np.arange(math.floor(lo), math.ceil(hi) + 1.0)
    A, _ = np.histogram(u[sel], bins=edges, weights=vals)
    return 0.5 * (edges[1:] + edges[:-1]), A


def _ramp_blur(x: np.ndarray, s: float) -> np.ndarray:
    """max(x, 0) convolved with a Gaussian of σ = s: x Φ(x/s) + s φ(x/s)."""
    from scipy.special import ndtr

    t = x / s
    return x * ndtr(t) + s * np.exp(-0.5 * t * t) / math.sqrt(2.0 * math.pi)


def end_model(u: np.ndarray, params, shape: str, sigma: float) -> np.ndarray:
    """b + (outline ⊗ Gaussian(σ) ⊗ 1-px box) at bin centres u, in closed form.

    The outline is W − (W − W_e)/T [R(u − u_t) − R(u − u_e)] − W_e H(u − u_e) (R the ramp, H the
    step, T = u_e − u_t); its blurred form uses R ⊗ G and H ⊗ G = Φ.
    """
    from scipy.special import ndtr

    b, params = params[0], params[1:]
    s = math.sqrt(sigma**2 + 1.0 / 12.0)
    if shape == "rectangle":
        W, u_e = params
        return b + W * ndtr((u_e - u) / s)
    if shape == "triangle":
        W, u_t, u_e = params
        W_e = 0.0
    else:
        W, u_t, u_e, W_e = params
    T = max(u_e - u_t, 1e-6)
    return b + W - (W - W_e) / T * (_ramp_blur(u - u_t, s) - _ramp_blur(u - u_e, s)) - W_e * ndtr((u - u_e) / s)


def fit_end(u: np.ndarray, A: np.ndarray, width_px: float, u_end_guess: float, blur_px: float) -> EndFit:
    """Fit the three end models to the width profile and choose by BIC (see the module notes)."""
    from scipy.optimize import least_squares

    n = u.size
    if n < 12:
        raise FeatureNotFoundError("the free end of the lever is too close to other features to be measured")
    sigma = max(float(blur_px), 0.3)
    span = float(u[-1] - u[0])
    fits = {}
    far = float(np.median(A[: max(5, n // 5)]))
    off = float(np.median(A[-5:]))
    W0 = max(far - off, 1.0)
    span_lo, span_hi = float(u[0]), float(u[-1])

    def solve(shape, x0):
        lb = [-2.0 * width_px, 0.2 * W0] + [span_lo] * (2 if shape != "rectangle" else 1)
        ub = [2.0 * width_px, 3.0 * W0] + [span_hi] * (2 if shape != "rectangle" else 1)
        if shape == "trapezoid":
            lb, ub = lb + [0.0], ub + [3.0 * W0]
        x0 = np.clip(np.asarray(x0, float), np.array(lb) + 1e-6, np.array(ub) - 1e-6)

        def res(p):
            r = end_model(u, p, shape, sigma) - A
            if shape != "rectangle" and p[2] > p[3]:  # u_t ≤ u_e
                r = r + 10.0 * (p[2] - p[3])
            return r

        return least_squares(res, x0, bounds=(lb, ub), x_scale=[W0, W0] + [span] * (len(x0) - 2))

    rect = solve("rectangle", [off, W0, u_end_guess])
    best_tri = best_trap = None
    for taper0 in (0.1, 0.25, 0.5, 1.0):
        ue = rect.x[2] + 0.5 * taper0 * W0
        tri = solve("triangle", [off, W0, ue - taper0 * W0, ue])
        if best_tri is None or tri.cost < best_tri.cost:
            best_tri = tri
        for we in (0.3, 0.6):
            trap = solve("trapezoid", [off, W0, rect.x[2] - taper0 * W0, rect.x[2], we * W0])
            if best_trap is None or trap.cost < best_trap.cost:
                best_trap = trap
    # the models are nested: start the larger ones from the smaller ones' optima too
    for x0 in ([*best_tri.x, 0.0], [rect.x[0], rect.x[1], rect.x[2] - 1.0, rect.x[2], rect.x[1]]):
        trap = solve("trapezoid", x0)
        if trap.cost < best_trap.cost:
            best_trap = trap
    for shape, r in (("rectangle", rect), ("triangle", best_tri), ("trapezoid", best_trap)):
        rss = float(2.0 * r.cost)
        k = r.x.size
        fits[shape] = (r, rss, n * math.log(max(rss, 1e-300) / n) + k * math.log(n))
    shape = min(fits, key=lambda s: fits[s][2])
    if shape == "trapezoid":
        tr = fits["trapezoid"][0].x
        # cut corners narrower than the blur cannot be told from a square end: that is a rectangle
        if tr[3] - tr[2] < 3.0 + 2.0 * sigma or tr[4] > 0.9 * tr[1]:
            shape = "rectangle"
    r, rss, _ = fits[shape]
    # flat or pointed undecided: the two families' end positions differ by a model uncertainty
    others = ["triangle"] if shape != "triangle" else ["rectangle", "trapezoid"]
    alt = min(others, key=lambda s_: fits[s_][2])
    spread = 0.0
    if fits[alt][2] - fits[shape][2] < DECISIVE_BIC:
        spread = abs(float(fits[alt][0].x[2 if alt == "rectangle" else 3]) - float(r.x[2 if shape == "rectangle" else 3]))
    k = r.x.size
    s2 = rss / max(n - k, 1)
    try:
        cov = np.linalg.pinv(r.jac.T @ r.jac) * s2
    except np.linalg.LinAlgError:  # pragma: no cover
        cov = np.full((k, k), np.inf)
    i_end = 2 if shape == "rectangle" else 3
    p = r.x[1:]
    if shape == "rectangle":
        taper, w_e = 0.0, float(p[0])
    elif shape == "triangle":
        taper, w_e = float(p[2] - p[1]), 0.0
    else:
        taper, w_e = float(p[2] - p[1]), float(p[3])
    gain = width_px / float(p[0])  # the count profile's width scale (noise makes it < 1)
    return EndFit(shape=shape, u_end=float(r.x[i_end]), u_end_error=float(math.sqrt(max(cov[i_end, i_end], 0.0))),
                  taper_px=taper, end_width_px=w_e * gain, width_px=float(p[0]),
                  bic={s: float(v[2]) for s, v in fits.items()}, noise=math.sqrt(s2), model_spread_px=spread)
