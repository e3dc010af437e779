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
linear). Every candidate of every row is refined in one vectorised iteration, with one call of
``field``; Newton starts at the minimum of the complex quadratic through the three nearest
samples (for complex samples), which is good to ~(sample step)³, so one evaluation of F, F′, F″
at the candidate and its interval's ends usually suffices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import ParameterError

#: ``field(rows)`` returns an evaluator for batch rows ``rows`` (m,; rows repeat, e.g. a row's
#: candidates three times over): ``evaluate(x)`` with x (m,) (one position per entry) returns an
#: array (k, m) of F, dF/dx, d²F/dx², … (k ≥ 1) in the units of the positions given to
#: :func:`find_minima`.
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
    window: tuple | None = None,
    *,
    field: FieldFactory | None = None,
    kink: float | np.ndarray | None = None,
    extrapolate: float = 0.0,
) -> Minima:
    """The minimum of |F| inside ``window`` for each row of sampled values (see module doc).

    - ``x`` (n,): increasing sample positions (any unit, e.g. x/L);
    - ``values`` (n,) or (rows, n): samples of F, complex or real (|F| is minimised);
    - ``window`` (lo, hi) in the units of ``x``: where a minimum counts (default: all samples);
      lo and hi may be arrays (rows,), one window per row, so that several searches (e.g. the four
      operating points of many contacts) run as one vectorised search;
    - ``field``: optional exact local evaluator (see :data:`FieldFactory`) for refinement; it is
      called once, for every row that needs refinement;
    - ``kink``: a position that is never an interior minimum (e.g. the kink of |z′| at x_c,
      where z″ jumps); an array (rows,) gives one per row (NaN: none);
    - ``extrapolate``: largest distance beyond the first/last sample at which an ``exterior``
      minimum is reported (0: never).
    """
    xs = np.asarray(x, float)
    raw = np.asarray(values)
    a_all = np.abs(raw)
    single = a_all.ndim == 1
    if single:
        raw, a_all = raw[None], a_all[None]
    if xs.ndim != 1 or xs.size == 0 or a_all.ndim != 2 or a_all.shape[1] != xs.size:
        raise ParameterError(f"values must have shape (n,) or (rows, n) with n = len(x) = {xs.size}, "
                             f"got {np.shape(values)}")
    if xs.size > 1 and (xs[1:] <= xs[:-1]).any():
        raise ParameterError("sample positions x must be strictly increasing")
    extrapolate = float(extrapolate)
    if not (math.isfinite(extrapolate) and extrapolate >= 0):
        raise ParameterError(f"extrapolate must be a finite distance ≥ 0, got {extrapolate!r}")
    with np.errstate(invalid="ignore", divide="ignore"):
        return _find_minima(xs, raw, a_all, single, window, field, kink, extrapolate)


def _rows(v, nb: int) -> np.ndarray:
    """``v`` (a number or an array of one entry per row) as an array (nb,) of floats."""
    v = np.asarray(v, float)
    return v if v.shape == (nb,) else np.broadcast_to(v, (nb,))


def _find_minima(xs, raw, a_all, single, window, field, kink, extrapolate) -> Minima:
    """:func:`find_minima` on validated input (``raw`` (rows, n) the samples, ``a_all`` their modulus)."""
    nb, n = a_all.shape
    lo_w, hi_w = (xs[0], xs[-1]) if window is None else window
    lo_w, hi_w = _rows(lo_w, nb), _rows(hi_w, nb)
    lever_max = a_all.max(axis=1)
    # each row's window is one run of samples (x increasing): its first and last sample
    first = np.searchsorted(xs, lo_w - _TOL)
    last = np.where(hi_w == hi_w, np.searchsorted(xs, hi_w + _TOL, side="right") - 1, -1)  # NaN: empty
    count = last - first + 1
    col = np.arange(n)
    inwin = (col >= first[:, None]) & (col <= last[:, None])  # (rows, n)
    x_out = np.full(nb, np.nan)
    f_out = np.full(nb, np.nan)
    kind = np.full(nb, "none", dtype=object)
    good = (lever_max > 0) & np.isfinite(a_all).all(axis=1) & (count > 0)
    v_win = np.where(inwin, a_all, np.inf)  # samples outside the window never win
    v_min = v_win.min(axis=1)

    # sampled local minima strictly inside the window, refined between their neighbours
    inner = np.zeros((nb, n), bool)
    if n >= 3:
        mid = a_all[:, 1:-1]
        inner[:, 1:-1] = (mid < a_all[:, :-2]) & (mid <= a_all[:, 2:]) & inwin[:, :-2] & inwin[:, 2:]
    if kink is not None:
        k_arr = _rows(kink, nb)
        inner &= ~(np.abs(xs - k_arr[:, None]) <= _TOL)
    inner &= good[:, None]
    rows_i, cols_i = np.nonzero(inner)

    # a minimum inside the first or last sample interval of the window shows up as an edge
    # minimum of the samples: the slope of |F|² at that edge decides whether it is a boundary
    has_inner = inner.any(axis=1)
    rest = np.nonzero(good & ~has_inner & (count >= 3))[0]
    if rest.size:
        edge = v_win[rest].argmin(axis=1)
        at_first, at_last = edge == first[rest], edge == last[rest]
        at_edge = at_first | at_last
        rows_e, left_e = rest[at_edge], at_first[at_edge]
    else:
        rows_e, left_e = rest, np.zeros(0, bool)
    if rows_e.size:
        fe, la = first[rows_e], last[rows_e]
        lo_e = np.where(left_e, xs[fe], xs[np.maximum(la - 1, 0)])
        hi_e = np.where(left_e, xs[np.minimum(fe + 1, n - 1)], xs[la])
        # vertex of the parabola through |F|² at the three edge samples (NaN where it is not convex)
        trip = np.where(left_e, fe, la - 2)[:, None] + _TRIPLE
        x_e = _vertex(xs[trip], a_all[rows_e[:, None], trip] ** 2)[0]
        mid_e = np.where(left_e, fe + 1, la - 1)  # the edge interval's inner sample
    else:
        lo_e = hi_e = x_e = np.zeros(0)
        mid_e = rows_e

    def parabola_inward():  # without a slope: the vertex lies in the edge interval
        return (x_e > lo_e) & (x_e < hi_e)

    if field is None:
        if rows_i.size:
            xr, fr = _parabola_min(xs, a_all, rows_i, cols_i)
            _take_smallest(rows_i, xr, fr, x_out, f_out, kind)
        if rows_e.size:
            inward = parabola_inward()
            if inward.any():
                rr = rows_e[inward]
                xr, fr = _parabola_min(xs, a_all, rr, mid_e[inward])
                _take_edge(rr, xr, fr, lo_e[inward], hi_e[inward], v_min, x_out, f_out, kind)
    elif rows_i.size or rows_e.size:
        # one refinement for every candidate: interior ones between their neighbours, edge ones
        # inside the edge interval (kept only where |F|² falls into the window there); both
        # start at the minimum of the local model of the samples
        n_i = rows_i.size
        rows_r = np.concatenate([rows_i, rows_e])
        cols_r = np.concatenate([cols_i, mid_e])
        # edge candidates start at that vertex, kept inside the edge interval
        inset = 0.01 * (hi_e - lo_e)
        e_lo, e_hi = lo_e + inset, hi_e - inset
        x0_e = np.minimum(np.maximum(np.where(np.isfinite(x_e), x_e, 0.5 * (lo_e + hi_e)), e_lo), e_hi)
        x_p = _parabola_min(xs, a_all, rows_i, cols_i)[0] if n_i else x0_e[:0]
        x_prior = np.concatenate([x_p, x0_e])  # the cruder |F|² starts
        x0 = _start(xs, raw, rows_r, cols_r, x_prior)
        if rows_e.size:
            x0 = np.concatenate([x0[:n_i], np.minimum(np.maximum(x0[n_i:], e_lo), e_hi)])
        lo_r = np.concatenate([xs[cols_i - 1], lo_e])
        hi_r = np.concatenate([xs[cols_i + 1], hi_e])
        edge = np.concatenate([np.zeros(n_i, int), np.where(left_e, -1, 1)])
        xr, fr, g_lo, g_hi = _refine(field(np.concatenate([rows_r] * 3)), x0, lo_r, hi_r, edge, x_prior)
        _take_smallest(rows_i, xr[:n_i], fr[:n_i], x_out, f_out, kind)
        if rows_e.size:
            if g_lo is None:  # F only: no slope at the edge
                inward = parabola_inward()
            else:
                inward = np.where(left_e, g_lo[n_i:] < 0, g_hi[n_i:] > 0)
            _take_edge(rows_e[inward], xr[n_i:][inward], fr[n_i:][inward], lo_e[inward], hi_e[inward], v_min,
                       x_out, f_out, kind)

    for r in np.nonzero(good & (kind == "none"))[0]:
        i = int(np.argmin(v_win[r]))
        x_out[r], f_out[r], kind[r] = xs[i], a_all[r, i], "boundary"

    if extrapolate > 0 and xs.size >= 3:
        _exterior(xs, a_all, x_out, f_out, kind, field, extrapolate)

    depth = f_out / np.where(lever_max > 0, lever_max, 1.0)
    if single:
        return Minima(x_out[0], f_out[0], depth[0], np.asarray(kind[0], dtype=object))
    return Minima(x_out, f_out, depth, kind)


_TRIPLE = np.arange(3)[None, :]


def _take_smallest(rows, xr, fr, x_out, f_out, kind) -> None:
    """Keep, per row, the refined interior candidate with the smallest |F|."""
    for r, xx, ff in zip(rows.tolist(), xr.tolist(), fr.tolist()):
        if kind[r] == "none" or ff < f_out[r]:
            x_out[r], f_out[r], kind[r] = xx, ff, "interior"


def _take_edge(rows, xr, fr, lo, hi, v_min, x_out, f_out, kind) -> None:
    """An edge candidate is interior when it lies strictly inside its interval and below every sample."""
    for r, xx, ff, l_, h_ in zip(rows.tolist(), xr.tolist(), fr.tolist(), lo.tolist(), hi.tolist()):
        if l_ + _TOL < xx < h_ - _TOL and ff <= v_min[r]:
            x_out[r], f_out[r], kind[r] = xx, ff, "interior"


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


def _start(xs, raw, rows, cols, x_start, iters: int = 2):
    """Start of the refinement: the minimum of |Q| for Q the cubic through the complex samples
    cols−1, cols, cols+1 and the next one on the side of ``x_start`` (the other side where there is
    none; a quadratic without a fourth sample), from ``x_start`` and within samples cols ± 1;
    ``x_start`` itself for real (modulus) samples. |F|² of the samples is only good to ~h², a
    complex F to ~h⁴ (sample step h), so one exact evaluation usually finishes the refinement."""
    if not np.iscomplexobj(raw):
        return x_start
    n = xs.size
    x_mid = xs[cols]
    um, up = xs[cols - 1] - x_mid, xs[cols + 1] - x_mid
    fm, f0, fp = raw[rows, cols - 1], raw[rows, cols], raw[rows, cols + 1]
    sm = (fm - f0) / um
    c = ((fp - f0) / up - sm) / (up - um)  # divided differences [0, m, p]
    # the fourth sample: Q = f0 + sm u + c u (u − um) + d u (u − um)(u − up)
    if n >= 4:
        k4 = cols + np.where(x_start > x_mid, 2, -2)
        k4 = np.where((k4 < 0) | (k4 >= n), 2 * cols - k4, k4)  # the other side where there is none
        u4 = xs[k4] - x_mid
        d = (((raw[rows, k4] - f0) / u4 - sm) / (u4 - um) - c) / (u4 - up)
    else:
        d = 0.0
    c, b = c - d * (um + up), sm - c * um + d * (um * up)
    c2, d3, d6 = 2 * c, 3 * d, 6 * d
    u = np.minimum(np.maximum(x_start - x_mid, um), up)  # (NaN stays NaN: no start there)
    for _ in range(iters):  # Newton on Re(Q̄ Q′) = 0, from the |F|² parabola's vertex (good to ~h²)
        q, dq = f0 + u * (b + u * (c + u * d)), b + u * (c2 + u * d3)
        qc = q.conj()
        g, dg = (qc * dq).real, np.abs(dq) ** 2 + (qc * (c2 + u * d6)).real
        u = np.minimum(np.maximum(np.where(dg > 0, u - g / dg, u), um), up)
    return np.where(np.isfinite(u), x_mid + u, x_start)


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


def _refine(evaluate3, x0, lo, hi, edge=None, x_prior=None):
    """Refined (x, |F|, g(lo), g(hi)) in [lo, hi] of m candidates with one exact evaluator.

    ``evaluate3`` evaluates 3m entries (the candidates three times over), so the first call
    takes lo, hi and x0 at once. With F″ a safeguarded Newton iteration on g = Re(F̄ F′) (g at
    the interval ends returned), with F only a golden-section search (g None). ``edge`` (m,)
    marks candidates in a window's first (−1) or last (+1) interval: where |F|² does not fall
    into the window there (g(lo) ≥ 0, resp. g(hi) ≤ 0) the candidate is dropped by the caller,
    so the iteration does not wait for it. ``x_prior`` (m,) is a cruder start that ``x0`` improves
    on (see :func:`_newton`).
    """
    x0, lo, hi = (np.array(a, float) for a in (x0, lo, hi))
    m = x0.size
    f = evaluate3(np.concatenate([lo, hi, x0]))
    if f.shape[0] >= 3:
        return _newton(evaluate3, f, x0, lo, hi, edge, x_prior)
    g = np.real(np.conj(f[0]) * f[1]) if f.shape[0] >= 2 else None
    x = _golden(lambda xx: evaluate3(np.concatenate([xx, xx, xx]))[:, :m], lo, hi)
    fx = np.abs(evaluate3(np.concatenate([x, x, x]))[0, :m])
    return (x, fx, None, None) if g is None else (x, fx, g[:m], g[m:2 * m])


def _newton(evaluate3, f, x, lo, hi, edge=None, x_prior=None, iters: int = 40):
    """Safeguarded Newton iteration on g = Re(F̄ F′) (a zero of d|F|²/dx), vectorised over entries.

    ``f`` holds F, F′, F″ at (lo, hi, x) from :func:`_refine`. It stops when every step is below
    1e-12, or is a Newton step below :data:`_LAST_STEP` whose remaining error, estimated from the
    observed convergence as step³/previous step² (the previous step of the first iteration is
    |x − x_prior|), is below :data:`_LAST_ERROR`: that last step is taken on the local quadratic
    model of |F|², |F|²min = |F|² − g²/g′, whose error is third order in the step. Where
    convergence is slow (F and F′ both small: a flat |F|), the estimate keeps it iterating.
    """
    m = x.size

    def g_and_dg(ff):
        F, dF, d2F = ff[0], ff[1], ff[2]
        Fc = F.conj()
        return (Fc * dF).real, np.abs(dF) ** 2 + (Fc * d2F).real

    # (called inside find_minima's errstate: divisions by zero and NaN are handled below)
    g3, _ = g_and_dg(f)
    glo, ghi = g3[:m], g3[m:2 * m]
    bracketed = (glo < 0) & (ghi > 0)
    if edge is None or not np.any(edge):
        dropped = np.zeros(m, bool)
    else:
        edge = np.asarray(edge)
        dropped = ((edge < 0) & ~(glo < 0)) | ((edge > 0) & ~(ghi > 0))
    fx = f[:, 2 * m:]
    if x_prior is None:
        prev = np.full(m, np.inf)
    else:
        prev = np.abs(x - np.asarray(x_prior, float))
        prev = np.where(prev == prev, prev, 0.0)  # no prior: NaN → 0
    for _ in range(iters):
        g, dg = g_and_dg(fx)
        lo = np.where(bracketed & (g < 0), x, lo)
        hi = np.where(bracketed & (g > 0), x, hi)
        xn = x - g / dg
        bad = ~np.isfinite(xn) | (xn < lo) | (xn > hi) | (dg <= 0)
        xn = np.where(bad, 0.5 * (lo + hi), xn)
        step = np.abs(xn - x)
        last = ~bad & (step < _LAST_STEP) & (step**3 <= _LAST_ERROR * prev**2)
        if ((step < 1e-12) | last | dropped).all():
            a2 = np.abs(fx[0]) ** 2
            model = np.sqrt(np.minimum(np.maximum(a2 - g * g / dg, 0.0), a2))
            return np.where(bad, x, xn), np.where(bad, np.sqrt(a2), model), glo, ghi
        x, prev = xn, step
        fx = evaluate3(np.concatenate([x, x, x]))[:, :m]
    return x, np.abs(fx[0]), glo, ghi


#: A Newton step on d|F|²/dx below this (in x units) whose estimated remaining error is below
#: _LAST_ERROR is the last one (see :func:`_newton`).
_LAST_STEP = 1e-7
_LAST_ERROR = 1e-13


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
