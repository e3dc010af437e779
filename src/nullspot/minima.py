"""The minimum of |F| along a lever from sampled values: the one null search of nullspot.

Any model that can sample a field F(x) (complex or real) on increasing positions x uses
:func:`find_minima`: the closed-form beam (:mod:`nullspot.nulls`), the 3-D finite-element model,
measured profiles. For each row of samples it returns the position, the value |F|min, the depth
|F|min / max|F| (maximum over all samples of the row, i.e. the whole lever) and the kind:

- ``interior``: a local minimum strictly inside the search window (a sampled local minimum, or
  a minimum inside the window's first/last sample interval), refined between its neighbours;
- ``boundary``: the smallest value in the window sits on its edge (no minimum inside);
- ``exterior``: (only with ``extrapolate`` > 0) a boundary minimum at the end of the sampled
  range whose |F| still falls outwards: the minimum of the local model of F beyond the end, e.g.
  a null pushed out through the free end, at most ``extrapolate`` beyond it;
- ``none``: no response (all samples zero) or non-finite samples.

Refinement uses, in order of preference, an exact local evaluator of F supplied by the model
(``field``): with F, F′, F″ a safeguarded Newton iteration on d|F|²/dx = 2 Re(F̄ F′) = 0; with F
only a golden-section search on |F|; without an evaluator a parabola through |F|² at the three
nearest samples (|F|² is smooth where F passes near zero, and exactly quadratic when F is locally
linear).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import ParameterError

#: ``field(rows)`` returns an evaluator for batch rows ``rows`` (m,): ``evaluate(x)`` with x (m,)
#: (one position per entry) returns an array (k, m) of F, dF/dx, d²F/dx², … (k ≥ 1) in the units
#: of the positions given to :func:`find_minima`.
FieldFactory = Callable[[np.ndarray], Callable[[np.ndarray], np.ndarray]]

KINDS: tuple[str, ...] = ("interior", "boundary", "exterior", "none")
_TOL = 1e-12  # positions closer than this (in x units) count as equal


@dataclass(frozen=True)
class Minima:
    """Result of :func:`find_minima`: arrays with one entry per row (0-d for one row of samples).

    ``x`` position, ``value`` |F| there, ``depth`` = value / max|F| over all samples of the row,
    ``kind`` one of :data:`KINDS` (position, value and depth are NaN for ``none``).
    """

    x: np.ndarray
    value: np.ndarray
    depth: np.ndarray
    kind: np.ndarray


def find_minima(
    x: np.ndarray,
    values: np.ndarray,
    window: tuple[float, float] | None = None,
    *,
    field: FieldFactory | None = None,
    kink: float | None = None,
    extrapolate: float = 0.0,
) -> Minima:
    """The minimum of |F| inside ``window`` for each row of sampled values (see module doc).

    - ``x`` (n,): increasing sample positions (any unit, e.g. x/L);
    - ``values`` (n,) or (rows, n): samples of F, complex or real (|F| is minimised);
    - ``window`` (lo, hi) in the units of ``x``: where a minimum counts (default: all samples);
    - ``field``: optional exact local evaluator (see :data:`FieldFactory`) for refinement;
    - ``kink``: a position that is never an interior minimum (e.g. the kink of |z′| at x_c,
      where z″ jumps);
    - ``extrapolate``: largest distance beyond the first/last sample at which an ``exterior``
      minimum is reported (0: never).
    """
    xs = np.asarray(x, float)
    a_all = np.abs(np.asarray(values))
    single = a_all.ndim == 1
    a_all = np.atleast_2d(a_all)
    if xs.ndim != 1 or xs.size == 0 or a_all.ndim != 2 or a_all.shape[1] != xs.size:
        raise ParameterError(f"values must have shape (n,) or (rows, n) with n = len(x) = {xs.size}, "
                             f"got {np.shape(values)}")
    if xs.size > 1 and np.any(np.diff(xs) <= 0):
        raise ParameterError("sample positions x must be strictly increasing")
    extrapolate = float(extrapolate)
    if not (math.isfinite(extrapolate) and extrapolate >= 0):
        raise ParameterError(f"extrapolate must be a finite distance ≥ 0, got {extrapolate!r}")
    lo_w, hi_w = (xs[0], xs[-1]) if window is None else (float(window[0]), float(window[1]))
    nb = a_all.shape[0]
    with np.errstate(invalid="ignore"):
        lever_max = np.max(a_all, axis=1)
    sel = np.nonzero((xs >= lo_w - _TOL) & (xs <= hi_w + _TOL))[0]
    gx = xs[sel]
    v = a_all[:, sel]
    x_out = np.full(nb, np.nan)
    f_out = np.full(nb, np.nan)
    kind = np.array(["none"] * nb, dtype=object)
    good = (lever_max > 0) & np.all(np.isfinite(a_all), axis=1) & (gx.size > 0)

    # sampled local minima strictly inside the window, refined between their neighbours
    inner = np.zeros_like(v, bool)
    inner[:, 1:-1] = (v[:, 1:-1] < v[:, :-2]) & (v[:, 1:-1] <= v[:, 2:])
    if kink is not None:
        inner &= np.abs(gx - kink)[None, :] > _TOL
    rows_i, cols_i = np.nonzero(inner & good[:, None])
    if rows_i.size:
        if field is None:
            xr, fr = _parabola_min(gx, v, rows_i, cols_i)
        else:
            xr, fr = _refine(field(rows_i), gx[cols_i], gx[cols_i - 1], gx[cols_i + 1])
        for r, xx, ff in zip(rows_i, xr, fr):
            if kind[r] == "none" or ff < f_out[r]:
                x_out[r], f_out[r], kind[r] = xx, ff, "interior"

    # a minimum inside the first or last sample interval of the window shows up as an edge
    # minimum of the samples: look at the slope of |F|² at that edge before calling it a boundary
    rest = np.nonzero(good & (kind == "none"))[0]
    if rest.size and gx.size >= 3:
        edge = np.argmin(v[rest], axis=1)
        at_edge = (edge == 0) | (edge == gx.size - 1)
        rows_e, idx_e = rest[at_edge], edge[at_edge]
        if rows_e.size:
            ev = None if field is None else field(rows_e)
            f_e = None if ev is None else ev(gx[idx_e])
            if f_e is not None and f_e.shape[0] >= 2:
                g = np.real(np.conj(f_e[0]) * f_e[1])
                inward = np.where(idx_e == 0, g < 0, g > 0)
            else:  # the parabola through the three edge samples has its vertex in the edge interval
                trip = np.where(idx_e[:, None] == 0, np.arange(3)[None, :], gx.size - 3 + np.arange(3)[None, :])
                xv = _vertex(gx[trip], v[rows_e[:, None], trip] ** 2)[0]
                inward = np.where(idx_e == 0, (xv > gx[0]) & (xv < gx[1]), (xv > gx[-2]) & (xv < gx[-1]))
            if np.any(inward):
                rr, ii = rows_e[inward], idx_e[inward]
                lo = np.where(ii == 0, gx[0], gx[-2])
                hi = np.where(ii == 0, gx[1], gx[-1])
                if field is None:
                    xr, fr = _parabola_min(gx, v, rr, np.where(ii == 0, 1, gx.size - 2))
                else:
                    xr, fr = _refine(field(rr), 0.5 * (lo + hi), lo, hi)
                for r, xx, ff, l_, h_ in zip(rr, xr, fr, lo, hi):
                    if l_ + _TOL < xx < h_ - _TOL and ff <= v[r].min():
                        x_out[r], f_out[r], kind[r] = xx, ff, "interior"

    for r in np.nonzero(good & (kind == "none"))[0]:
        i = int(np.argmin(v[r]))
        x_out[r], f_out[r], kind[r] = gx[i], v[r, i], "boundary"

    if extrapolate > 0 and xs.size >= 3:
        _exterior(xs, a_all, x_out, f_out, kind, field, extrapolate)

    depth = f_out / np.where(lever_max > 0, lever_max, 1.0)
    if single:
        return Minima(x_out[0], f_out[0], depth[0], np.asarray(kind[0], dtype=object))
    return Minima(x_out, f_out, depth, kind)


def _exterior(xs, a_all, x_out, f_out, kind, field, extrapolate) -> None:
    """Turn boundary minima at the end of the sampled range into extrapolated exterior minima."""
    ends = np.nonzero((kind == "boundary") & ((np.abs(x_out - xs[0]) <= _TOL) | (np.abs(x_out - xs[-1]) <= _TOL)))[0]
    if not ends.size:
        return
    right = np.abs(x_out[ends] - xs[-1]) <= _TOL
    xe = np.where(right, xs[-1], xs[0])
    f_e = None if field is None else field(ends)(xe)
    if f_e is not None and f_e.shape[0] >= 2:
        # F locally linear: |F|² = |F_e|² + 2 s (x − x_e) + |F′_e|² (x − x_e)², s = Re(F̄_e F′_e)
        s = np.real(np.conj(f_e[0]) * f_e[1])
        d2 = np.abs(f_e[1]) ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            xm = xe - s / d2
            fm = np.abs(np.imag(np.conj(f_e[0]) * f_e[1])) / np.sqrt(d2)
        ok = d2 > 0
    else:
        trip = np.where(right[:, None], xs.size - 3 + np.arange(3)[None, :], np.arange(3)[None, :])
        xm, fm2, ok = _vertex(xs[trip], a_all[ends[:, None], trip] ** 2)
        fm = np.sqrt(np.maximum(fm2, 0.0))
    dist = np.where(right, xm - xe, xe - xm)
    ok &= np.isfinite(xm) & (dist > _TOL) & (dist <= extrapolate)
    for r, xx, ff in zip(ends[ok], xm[ok], fm[ok]):
        x_out[r], f_out[r], kind[r] = xx, min(ff, f_out[r]), "exterior"


def _vertex(x3: np.ndarray, y3: np.ndarray):
    """Vertex (x, y) of the parabolas through rows of three points, and whether each is convex."""
    x0, x1, x2 = x3[:, 0], x3[:, 1], x3[:, 2]
    y0, y1, y2 = y3[:, 0], y3[:, 1], y3[:, 2]
    d = (x0 - x1) * (x0 - x2) * (x1 - x2)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d
        b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d
        xm = -b / (2 * a)
    convex = (d != 0) & (a > 0)
    xm = np.where(convex, xm, np.nan)
    ym = y1 + a * (xm - x1) ** 2 + (2 * a * x1 + b) * (xm - x1)
    return xm, ym, convex


def _parabola_min(gx, v, rows, cols):
    """Parabola through |F|² at the samples cols−1, cols, cols+1 of each row: (x, |F|) at its vertex.

    Falls back to the middle sample when the parabola is not convex or its vertex leaves the
    three points; |F| is never reported above the middle sample.
    """
    trip = cols[:, None] + np.arange(-1, 2)[None, :]
    x3 = gx[trip]
    y3 = v[rows[:, None], trip]
    xm, ym, convex = _vertex(x3, y3**2)
    ok = convex & (xm >= x3[:, 0]) & (xm <= x3[:, 2])
    xm = np.where(ok, xm, x3[:, 1])
    fm = np.where(ok, np.sqrt(np.maximum(ym, 0.0)), y3[:, 1])
    return xm, np.minimum(fm, y3[:, 1])


def _refine(evaluate, x0, lo, hi):
    """Refined (x, |F|) in [lo, hi] with an exact evaluator: Newton with F″, golden section without."""
    x0, lo, hi = (np.array(a, float) for a in (x0, lo, hi))
    if evaluate(x0).shape[0] >= 3:
        x = _newton(evaluate, x0, lo, hi)
    else:
        x = _golden(evaluate, lo, hi)
    return x, np.abs(evaluate(x)[0])


def _newton(evaluate, x, lo, hi, iters: int = 40):
    """Safeguarded Newton iteration on g = Re(F̄ F′) (a zero of d|F|²/dx), vectorised over entries."""

    def g_and_dg(xx):
        f = evaluate(xx)
        F, dF, d2F = f[0], f[1], f[2]
        return np.real(np.conj(F) * dF), np.abs(dF) ** 2 + np.real(np.conj(F) * d2F)

    glo, _ = g_and_dg(lo)
    ghi, _ = g_and_dg(hi)
    bracketed = (glo < 0) & (ghi > 0)
    for _ in range(iters):
        g, dg = g_and_dg(x)
        lo = np.where(bracketed & (g < 0), x, lo)
        hi = np.where(bracketed & (g > 0), x, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = x - g / dg
        bad = ~np.isfinite(xn) | (xn < lo) | (xn > hi) | (dg <= 0)
        xn = np.where(bad, 0.5 * (lo + hi), xn)
        conv = np.abs(xn - x) < 1e-12
        x = xn
        if np.all(conv):
            break
    return x


def _golden(evaluate, a, b, iters: int = 30):
    """Golden-section search for the minimum of |F| in [a, b], vectorised over entries."""
    gr = (math.sqrt(5) - 1) / 2
    a, b = a.copy(), b.copy()
    c, d = b - gr * (b - a), a + gr * (b - a)
    fc, fd = np.abs(evaluate(c)[0]), np.abs(evaluate(d)[0])
    for _ in range(iters):
        left = fc < fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new = np.where(left, b - gr * (b - a), d)
        d_new = np.where(left, c, a + gr * (b - a))
        probe = np.where(left, c_new, d_new)
        fp = np.abs(evaluate(probe)[0])
        fc, fd = np.where(left, fp, fd), np.where(left, fc, fp)
        c, d = c_new, d_new
    return 0.5 * (a + b)
