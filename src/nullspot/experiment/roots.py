"""Zeros of sampled curves: where samples change sign, and the zero crossing of a smooth
(polynomial) fit of y(x) with a confidence interval.

* :func:`sign_changes`, :func:`first_zero` — the sign changes of samples and the linearly
  interpolated first zero (the one home of these helpers in the experiment package).
* :func:`zero_crossing` (with :func:`fit_poly`) — used for both the D-NS (signed resonant response, or resonance − antiresonance branch gap) and the
D-ESBS (domain contrast). The fit is weighted least squares, its degree chosen by BIC among
1…``max_degree``; the covariance is inflated by the reduced χ² when the scatter exceeds the stated
errors. The root's interval is the delta method with a Student-t quantile (default), the Fieller-type
inverted test (:func:`fieller_interval`: where the fit is not significantly different from zero)
or a pairs bootstrap over positions. A root outside the measured span is an explicit extrapolation.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import AnalysisError

__all__ = ["PolyFit", "ZeroCrossing", "beyond_free_end", "fieller_interval", "first_zero", "fit_poly",
           "sign_changes", "zero_crossing"]


def sign_changes(y, *, include_zeros: bool = False) -> np.ndarray:
    """Indices i where y[i] and y[i+1] have opposite signs (``include_zeros``: or one is 0)."""
    y = np.asarray(y, float)
    prod = np.sign(y[:-1]) * np.sign(y[1:])
    return np.flatnonzero(prod <= 0 if include_zeros else prod < 0)


def first_zero(x, y) -> float | None:
    """Linear interpolation of the first sign change (or zero sample) of y(x), or None."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    s = sign_changes(y, include_zeros=True)
    if s.size == 0:
        return None
    i = s[0]
    return float(x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i]))


def _first_change_midpoint(x: np.ndarray, y: np.ndarray) -> float | None:
    """Midpoint of the first pair of samples (in x order) between which y changes sign."""
    order = np.argsort(x)
    xs = x[order]
    ch = sign_changes(y[order])
    return None if ch.size == 0 else float(0.5 * (xs[ch[0]] + xs[ch[0] + 1]))


@dataclass(frozen=True)
class PolyFit:
    """Weighted polynomial fit; ``coef`` highest power first (numpy.polyval order), in units of
    the centred/scaled variable u = (x − x_mid)/x_scale."""

    coef: np.ndarray
    cov: np.ndarray
    x_mid: float
    x_scale: float
    dof: int
    red_chi2: float

    @property
    def degree(self) -> int:
        return len(self.coef) - 1

    def _u(self, x):
        return (np.asarray(x, float) - self.x_mid) / self.x_scale

    def __call__(self, x):
        return np.polyval(self.coef, self._u(x))

    def derivative(self, x):
        return np.polyval(np.polyder(self.coef), self._u(x)) / self.x_scale

    def std(self, x):
        """Standard error of the fitted curve at x."""
        u = np.atleast_1d(self._u(x))
        V = np.vander(u, self.degree + 1)
        return np.sqrt(np.einsum("ij,jk,ik->i", V, self.cov, V)).reshape(np.shape(x))

    def derivative_std(self, x):
        """Standard error of the fitted curve's slope dy/dx at x."""
        u = np.atleast_1d(self._u(x))
        powers = np.arange(self.degree, -1, -1)
        dV = powers * u[:, None] ** np.maximum(powers - 1, 0) / self.x_scale
        var = np.einsum("ij,jk,ik->i", dV, self.cov, dV)
        return np.sqrt(np.maximum(var, 0.0)).reshape(np.shape(x))


def _usable(x, y, sigma=None, *, positive_sigma: bool = False):
    """(x, y, sigma) restricted to the rows where all are finite (and sigma > 0 if asked)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if sigma is not None:
        sigma = np.asarray(sigma, float)
        ok &= np.isfinite(sigma) & ((sigma > 0) if positive_sigma else True)
    return x[ok], y[ok], None if sigma is None else sigma[ok]


def fit_poly(x, y, sigma=None, degree: int | str = "auto", max_degree: int = 3, *,
             relative_errors: bool = False) -> PolyFit:
    """Weighted polynomial fit of y(x); ``degree="auto"`` picks by BIC (needs ≥ degree+3 points).

    The covariance uses the stated ``sigma``, inflated by the reduced χ² when the residual scatter
    exceeds them; ``relative_errors=True`` takes ``sigma`` as relative weights only and the scale
    from the residual scatter (the reduced χ², up or down), for errors whose absolute size is not
    known (e.g. a pixel scatter that includes structure within the domains)."""
    x, y, sigma = _usable(x, y, sigma, positive_sigma=True)
    n = x.size
    if n < 2:
        raise AnalysisError(f"need at least 2 usable points for a fit, have {n}")
    if sigma is None:
        w = np.ones(n)
    else:  # the stated errors as they are: a floor (it was 1 % of the median |y|) would replace
        # them by a fixed per-point error and make the interval independent of the noise
        w = 1.0 / np.maximum(sigma, 1e-300)
    x_mid = 0.5 * (x.min() + x.max())
    x_scale = max(0.5 * (x.max() - x.min()), 1e-12)
    u = (x - x_mid) / x_scale
    if degree == "auto":
        cands = [d for d in range(1, max_degree + 1) if n >= d + 3] or [1]
    else:
        cands = [int(degree)]
        if n < cands[0] + 1:
            raise AnalysisError(f"degree {cands[0]} needs at least {cands[0] + 1} points, have {n}")
    best = None
    for d in cands:
        V = np.vander(u, d + 1) * w[:, None]
        coef, *_ = np.linalg.lstsq(V, y * w, rcond=None)
        rss = float(np.sum((V @ coef - y * w) ** 2))
        bic = n * math.log(max(rss, 1e-300) / n) + (d + 1) * math.log(n)
        if best is None or bic < best[0] - 1e-9:
            best = (bic, d, coef, rss, V)
    _, d, coef, rss, V = best
    dof = n - (d + 1)
    try:
        cov = np.linalg.inv(V.T @ V)
    except np.linalg.LinAlgError:
        raise AnalysisError("the fit is singular (positions repeated?)") from None
    red = rss / dof if dof > 0 else float("nan")
    if sigma is None or relative_errors:
        scale = red if dof > 0 else float("inf")
    else:
        scale = max(red, 1.0) if dof > 0 else 1.0
    return PolyFit(coef=coef, cov=cov * scale, x_mid=x_mid, x_scale=x_scale, dof=dof, red_chi2=red)


@dataclass(frozen=True)
class ZeroCrossing:
    """Where the fitted curve crosses zero (None when it does not within the allowed range)."""

    position: float | None
    ci: tuple[float, float] | None
    stderr: float | None
    inside_span: bool
    span: tuple[float, float]
    slope: float | None  # dy/dx at the root
    degree: int
    method: str
    note: str

    def to_dict(self) -> dict:
        """JSON-ready dict of the crossing: position, interval, span and flags."""
        d = asdict(self)
        d["ci"] = None if self.ci is None else [float(self.ci[0]), float(self.ci[1])]
        d["span"] = [float(self.span[0]), float(self.span[1])]
        return d


def _roots(fit: PolyFit, lo: float, hi: float) -> np.ndarray:
    r = np.roots(fit.coef) if fit.degree > 0 else np.array([])
    r = r[np.abs(r.imag) < 1e-9 * max(1.0, np.max(np.abs(r)) if r.size else 1.0)].real
    x = fit.x_mid + fit.x_scale * r
    return np.sort(x[(x >= lo) & (x <= hi)])


def _pick_root(fit: PolyFit, x: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float | None:
    roots = _roots(fit, lo, hi)
    if roots.size == 0:
        return None
    # where the data change sign (first change, in position order), else the end nearer zero
    target = _first_change_midpoint(x, y)
    if target is None:
        ys = y[np.argsort(x)]
        target = x.min() if abs(ys[0]) < abs(ys[-1]) else x.max()
    return float(roots[np.argmin(np.abs(roots - target))])


def zero_crossing(
    x, y, sigma=None, *, degree: int | str = "auto", max_degree: int = 3, level: float = 0.95,
    extrapolate: float = 1.0, bootstrap: int = 0, seed: int = 0, local: int | str | None = "auto",
    local_degree: int | str = "auto", relative_errors: bool = False, model_error: bool = False,
    span: tuple[float, float] | None = None, interval: str = "delta",
) -> tuple[ZeroCrossing, PolyFit]:
    """Zero of a smooth fit of y(x) with a ``level`` confidence interval.

    ``local``: fit only the ``local`` positions nearest to a first global estimate of the root
    (``"auto"``: max(8, n/3) of them when n ≥ 12, else all). A lever response has a kink at the
    tip contact, so one low-order polynomial over a long span is biased; the local fit is not.
    ``local_degree``: the local fit's degree (``"auto"``: ``degree``, at most 2). A degree chosen
    from the same data (BIC between a line and a quadratic) biases the root where the curvature is
    near the detection threshold: the line is picked in the runs whose noise hides the curvature,
    and its interval ignores that choice; a fixed quadratic has no such selection bias.

    ``extrapolate``: how far beyond the measured span (in units of the span length) a root is
    accepted. ``bootstrap`` > 0 replaces the delta-method interval by percentiles of that many
    pairs-bootstrap refits (same degree). ``relative_errors``: see :func:`fit_poly` (the interval
    then uses the Student-t quantile of the residual degrees of freedom). ``model_error``: add the
    change of the root with one degree more to its error also inside the span (for curves whose
    shape the polynomial follows only approximately, e.g. a contrast bending near the free end).
    ``span``: the measured span (default: that of ``x``), when some measured positions are left out
    of the fit; a root inside it is not an extrapolation.
    ``interval="fieller"``: the interval is :func:`fieller_interval` (the positions where the fitted
    curve is not significantly different from zero) instead of the delta method's x0 ± q·se.
    """
    from scipy import stats

    xs, ys, sg = _usable(x, y, sigma)
    if xs.size < 2:
        raise AnalysisError(f"need at least 2 positions with a value, have {xs.size}")
    fit = fit_poly(xs, ys, sg, degree=degree, max_degree=max_degree, relative_errors=relative_errors)
    span = (float(xs.min()), float(xs.max())) if span is None else (float(span[0]), float(span[1]))
    width = span[1] - span[0]
    lo, hi = span[0] - extrapolate * width, span[1] + extrapolate * width
    x0 = _pick_root(fit, xs, ys, lo, hi)
    m = None
    if local == "auto":
        m = max(8, xs.size // 3) if xs.size >= 12 else None
    elif local is not None:
        m = int(local)
    if m is not None and m < xs.size:
        centre = x0
        if centre is None:
            centre = _first_change_midpoint(xs, ys)
        if centre is None:
            centre = 0.5 * (span[0] + span[1])
        centre = min(max(centre, span[0]), span[1])
        near = np.sort(np.argsort(np.abs(xs - centre), kind="stable")[:m])
        xs_l, ys_l = xs[near], ys[near]
        sg_l = None if sg is None else sg[near]
        fit = fit_poly(xs_l, ys_l, sg_l, degree=degree if local_degree == "auto" else local_degree,
                       max_degree=min(max_degree, 2), relative_errors=relative_errors)
        x0 = _pick_root(fit, xs_l, ys_l, lo, hi)
        xs, ys, sg = xs_l, ys_l, sg_l
    method = "delta" if bootstrap <= 0 else f"bootstrap({bootstrap})"
    if x0 is None:
        return ZeroCrossing(None, None, None, False, span, None, fit.degree, method,
                            f"no zero crossing of the degree-{fit.degree} fit within "
                            f"[{lo:.4g}, {hi:.4g}]"), fit
    slope = float(fit.derivative(x0))
    se = float(fit.std(x0) / abs(slope)) if slope != 0 else float("inf")
    inside = span[0] <= x0 <= span[1]
    model_se = None
    if (not inside or model_error) and xs.size >= fit.degree + 3:
        # an extrapolated root depends on the degree more than on the noise: the largest change
        # of the root with one degree less or more is added to its error (model uncertainty);
        # inside the span (``model_error``) the change with one degree more
        shifts = []
        for d in (fit.degree - 1, fit.degree + 1):
            if d < 1 or (inside and d < fit.degree):
                continue
            try:
                alt = _roots(fit_poly(xs, ys, sg, degree=d, relative_errors=relative_errors), lo, hi)
            except AnalysisError:
                continue
            shifts.append(float(np.min(np.abs(alt - x0))) if alt.size else float("inf"))
        if model_error and xs.size > fit.degree + 4:
            # and the change when the two positions farthest from the root are left out (a
            # polynomial that follows the curve only approximately moves its root with the window)
            keep = np.sort(np.argsort(np.abs(xs - x0), kind="stable")[:xs.size - 2])
            try:
                alt = _roots(fit_poly(xs[keep], ys[keep], None if sg is None else sg[keep], degree=fit.degree,
                                      relative_errors=relative_errors), lo, hi)
                shifts.append(float(np.min(np.abs(alt - x0))) if alt.size else float("inf"))
            except AnalysisError:
                pass
        model_se = max(shifts) if shifts else float("inf")
        se = math.hypot(se, model_se)
    if bootstrap > 0 and xs.size >= fit.degree + 3:
        rng = np.random.default_rng(seed)
        vals = []
        for _ in range(int(bootstrap)):
            idx = rng.integers(0, xs.size, xs.size)
            if np.unique(xs[idx]).size < fit.degree + 1:
                continue
            try:
                f2 = fit_poly(xs[idx], ys[idx], None if sg is None else sg[idx], degree=fit.degree,
                              relative_errors=relative_errors)
            except AnalysisError:
                continue
            r = _roots(f2, lo, hi)
            if r.size:
                vals.append(float(r[np.argmin(np.abs(r - x0))]))
        if len(vals) >= 20:
            a = (1 - level) / 2
            ci = (float(np.quantile(vals, a)), float(np.quantile(vals, 1 - a)))
            se = float(np.std(vals))
        else:
            method = "delta"
            ci = None
    else:
        ci = None
    if ci is None:
        if math.isfinite(se) and fit.dof > 0:
            q = stats.t.ppf(0.5 + level / 2, fit.dof) if sigma is None or relative_errors or fit.red_chi2 > 1 else \
                stats.norm.ppf(0.5 + level / 2)
        else:
            q = stats.norm.ppf(0.5 + level / 2)
        half = q * se if math.isfinite(se) else float("inf")
        ci = (x0 - half, x0 + half)
        if interval == "fieller" and math.isfinite(se):
            fl = fieller_interval(fit, x0, q, (lo, hi))
            if fl is not None:
                # the model-error part (if any) widens each side as it widens the delta interval
                extra = 0.0 if model_se is None else q * model_se
                ci = (x0 - math.hypot(x0 - fl[0], extra), x0 + math.hypot(fl[1] - x0, extra))
                method = "fieller"
    if inside:
        note = "inside the measured span"
    else:
        side = "below" if x0 < span[0] else "above"
        note = (f"outside the measured span ({side} {span[0]:.4g}–{span[1]:.4g}); "
                f"extrapolated with the degree-{fit.degree} fit")
    if model_se is not None:
        note += f"; the error includes the change of the root with the degree ({model_se:.3g})"
    if fit.dof == 0:
        note += "; exact fit (no residual degrees of freedom): interval from the stated errors only"
    return ZeroCrossing(float(x0), (float(ci[0]), float(ci[1])), se, inside, span, slope,
                        fit.degree, method, note), fit


def fieller_interval(fit: PolyFit, x0: float, q: float, limits: tuple[float, float]) -> tuple[float, float] | None:
    """Fieller-type confidence interval of the root x0 of a fitted polynomial: the connected set of
    x around x0 where |ŷ(x)| ≤ q·sd(ŷ(x)), i.e. where the fit is not significantly different from
    zero at the level of the quantile ``q`` (the inverted test, exact for a linear model with
    Gaussian errors). Unlike the delta method x0 ± q·sd(ŷ(x0))/|ŷ'(x0)| it follows the
    uncertainty of the slope: a shallow crossing gets a wide, asymmetric interval. The boundaries
    are roots of the polynomial ŷ(u)² − q²·v(u)ᵀCv(u) (degree 2d) in the scaled variable; a side
    without a boundary within ``limits`` (the range where a root is accepted) ends there. None
    when x0 itself is not inside the set (a degenerate fit)."""
    d = fit.degree
    cov = fit.cov
    # v(u)ᵀ C v(u) as a polynomial (highest power first): Σ_ij C_ij u^(d-i) u^(d-j)
    var = np.zeros(2 * d + 1)
    for i in range(d + 1):
        for j in range(d + 1):
            var[i + j] += cov[i, j]
    poly = np.polysub(np.polymul(fit.coef, fit.coef), q * q * var)
    u0 = float(fit._u(x0))
    if np.polyval(poly, u0) > 0:
        return None
    r = np.roots(poly) if np.any(poly[:-1]) else np.array([])
    if r.size:
        r = r[np.abs(r.imag) < 1e-9 * max(1.0, float(np.max(np.abs(r))))].real
    xs = fit.x_mid + fit.x_scale * np.sort(r)
    below, above = xs[xs < x0], xs[xs > x0]
    lo = float(below.max()) if below.size and below.max() > limits[0] else float(limits[0])
    hi = float(above.min()) if above.size and above.min() < limits[1] else float(limits[1])
    return lo, hi


def beyond_free_end(position: float | None, ci, free_end_um: float | None) -> dict:
    """Whether a zero lies beyond the free end of the lever, at stage position ``free_end_um``
    (positions run toward the free end): ``{"beyond_free_end": bool or None (free end or zero
    unknown), "beyond_free_end_um": extrapolated distance beyond the end or None,
    "beyond_free_end_ci_um": its interval or None}``. Such a zero is not a position on the lever."""
    if position is None or free_end_um is None or not math.isfinite(free_end_um):
        return {"beyond_free_end": None, "beyond_free_end_um": None, "beyond_free_end_ci_um": None}
    if position <= free_end_um:
        return {"beyond_free_end": False, "beyond_free_end_um": None, "beyond_free_end_ci_um": None}
    return {"beyond_free_end": True, "beyond_free_end_um": float(position - free_end_um),
            "beyond_free_end_ci_um": None if ci is None else [float(ci[0] - free_end_um), float(ci[1] - free_end_um)]}
