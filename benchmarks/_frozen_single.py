"""Frozen copy of the single-call operating-point path before issue #13, for benchmarks only.

benchmarks/bench_solver.py times it against ``nullspot.operating_points`` in the same process.
These are the functions of nullspot/resonance.py (eigenfrequencies, complex_eigenfrequency,
damped_peak, resonances), nullspot/minima.py (find_minima, _refine, _newton) and nullspot/nulls.py
(_beam_field, operating_points_batch) as of commit 82d0db5, verbatim; the helpers they call that
did not change are imported. With :mod:`_frozen_solver` as the BeamModel it is the pre-#13 single
call; with the current solver it isolates what the caller's rewrite gained. Do not edit it (it is
the baseline, not a second implementation).
"""

from __future__ import annotations

import math

import numpy as np

from nullspot.defaults import DISPLACEMENT_WINDOW, QUASISTATIC_HZ, SLOPE_WINDOW
from nullspot.errors import ParameterError
from nullspot.minima import _TOL, Minima, _exterior, _golden, _parabola_min, _vertex
from nullspot.nulls import ES_UNIT, GRID_POINTS, NullPoint, OperatingPoints, _check_window, rebound
from nullspot.probe import BETA1_L
from nullspot.resonance import (_BETA_CC, MIN_PEAK_Q, NO_PEAK_NOTE, PIEZO_UNIT, Resonance, ResonanceNotFoundError,
                                _illinois, quality_factor, tip_mass_lower_bound)

BeamModel = object  # annotations only: the model class is whatever the caller passes


def eigenfrequencies(bm: BeamModel, n_modes: int = 1) -> np.ndarray:
    """Undamped eigenfrequencies (Hz) of the first ``n_modes`` modes, shape (batch, n_modes).

    The scan starts well below the lowest mode the lever can have (20× below
    :func:`tip_mass_lower_bound`, which a contact only raises) and stops above the n-th
    clamped–clamped mode of the solved span, the stiffest boundary condition a contact can impose.
    """
    if not 1 <= n_modes <= len(_BETA_CC):
        raise ParameterError(f"n_modes must be in 1..{len(_BETA_CC)}, got {n_modes!r}")
    bu = bm.undamped()
    nb = bm.batch_size
    f_free = bm.probe.free_resonance_hz
    span = bm.layout.contact
    f_hi = 1.3 * f_free * (_BETA_CC[n_modes - 1] / (BETA1_L * span)) ** 2
    f_hi = min(f_hi, 0.999 * bu.max_frequency())
    f_lo = 0.05 * tip_mass_lower_bound(bm.probe)
    # 5 % steps: contact modes of a cantilever are never that close (f2/f1 > 2.5)
    grid = np.geomspace(f_lo, f_hi, int(math.log(f_hi / f_lo) / math.log(1.05)) + 2)
    det = bu.determinant(2 * np.pi * np.broadcast_to(grid, (nb, grid.size))).real
    sgn = np.sign(det)
    change = sgn[:, 1:] * sgn[:, :-1] < 0
    out = np.full((nb, n_modes), np.nan)
    for m in range(n_modes):
        has = change.sum(axis=1) > m
        if not np.any(has):
            continue
        idx = np.argmax(np.cumsum(change, axis=1) > m, axis=1)
        rows = np.nonzero(has)[0]
        lo, hi = grid[idx[rows]], grid[idx[rows] + 1]
        flo, fhi = det[rows, idx[rows]], det[rows, idx[rows] + 1]
        sub = bu.subset(rows)

        def fun(f, sub=sub):
            return sub.determinant(2 * np.pi * f).real

        out[rows, m] = _illinois(fun, lo, hi, flo, fhi)
    return out


def complex_eigenfrequency(bm: BeamModel, f_start: np.ndarray, maxiter: int = 60) -> np.ndarray:
    """Damped eigenfrequency ω*/2π (complex Hz) near ``f_start``, by secant iteration."""
    f0 = np.asarray(f_start, complex)
    w0 = 2 * np.pi * f0
    w1 = w0 * (1 + 1e-5) + 1j * 1e-5 * np.abs(w0)
    d0 = bm.determinant(w0, analytic=True)
    d1 = bm.determinant(w1, analytic=True)
    for _ in range(maxiter):
        denom = d1 - d0
        step = np.where(denom != 0, d1 * (w1 - w0) / np.where(denom != 0, denom, 1), 0)
        w0, d0 = w1, d1
        w1 = w1 - step
        if np.all(np.abs(step) <= 1e-14 * np.abs(w1)):
            break
        d1 = bm.determinant(w1, analytic=True)
    return w1 / (2 * np.pi)


def damped_peak(bm: BeamModel, f_center: np.ndarray, half_width: np.ndarray,
                x_over_l: float = 0.5, amplitudes: np.ndarray = PIEZO_UNIT) -> np.ndarray:
    """Frequency of the maximum of |z(x)| within f_center ± half_width (vectorised zoom search)."""
    fc = np.asarray(f_center, float)
    hw = np.asarray(half_width, float)
    lo, hi = fc - hw, fc + hw
    npts = 17
    best = fc
    for _ in range(5):
        grid = lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, npts)[None, :]
        z = bm.point_fields(2 * np.pi * grid, x_over_l, amplitudes)[0]
        a = np.abs(z)
        i = np.clip(np.argmax(a, axis=1), 1, npts - 2)
        rows = np.arange(grid.shape[0])
        best = grid[rows, i]
        step = (hi - lo) / (npts - 1)
        lo, hi = best - step, best + step
    # final parabolic step on |z|² around the best point
    grid = np.stack([best - step / 4, best, best + step / 4], axis=1)
    a = np.abs(bm.point_fields(2 * np.pi * grid, x_over_l, amplitudes)[0]) ** 2
    den = a[:, 0] - 2 * a[:, 1] + a[:, 2]
    shift = np.where(den < 0, 0.5 * (a[:, 0] - a[:, 2]) / np.where(den != 0, den, 1) * step / 4, 0.0)
    return best + np.clip(shift, -step / 4, step / 4)


def resonances(bm: BeamModel, x_over_l: float = 0.5, mode: int = 1) -> list[Resonance]:
    """Contact resonance ``mode`` (1 = first contact mode) for every batch entry of ``bm``.

    The peak is searched in |z(x_over_l)| under piezo drive; for mode 2 at mid-lever (a node of
    the second mode is close by) pass another position, e.g. 0.3.
    """
    if not np.any(np.broadcast_to(bm.k1, (bm.batch_size,)) > 0) and not np.any(bm.c1 > 0):
        raise ResonanceNotFoundError(
            "the piezo drive couples through the normal contact (k1, c1); with k1 = c1 = 0 there is "
            "no contact resonance to find"
        )
    if mode not in (1, 2, 3):
        raise ParameterError(f"mode must be 1, 2 or 3, got {mode!r}")
    fu = eigenfrequencies(bm, mode)[:, mode - 1]
    if np.any(~np.isfinite(fu)):
        raise ResonanceNotFoundError(f"could not bracket contact mode {mode}")
    fstar = complex_eigenfrequency(bm, fu)
    q = quality_factor(fstar)
    ok = np.isfinite(fstar) & (np.abs(fstar.real - fu) < 0.5 * fu)
    fr = np.where(ok, fstar.real, fu)
    hw = np.where(np.isfinite(q) & ok, np.minimum(4 * fr / (2 * np.where(np.isfinite(q), q, 1)), 0.4 * fr),
                  1e-6 * fr)
    fcr = damped_peak(bm, fr, hw, x_over_l)
    no_peak = q < MIN_PEAK_Q
    fcr = np.where(no_peak, np.nan, fcr)
    return [Resonance(float(a), float(b), float(c), complex(d), NO_PEAK_NOTE if e else "")
            for a, b, c, d, e in zip(fcr, fu, q, fstar, no_peak)]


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


def _beam_field(bm: BeamModel, omega, amps: np.ndarray, order: int):
    """:data:`~nullspot.minima.FieldFactory` of the beam: F = z^(order) and two x/L-derivatives, exact."""
    nb = bm.batch_size
    L = bm.probe.length

    def for_rows(rows):
        sub, om = (bm, omega) if nb == 1 else (bm.subset(rows), omega[rows] if np.ndim(omega) else omega)
        sol = sub.pointwise(om, amps, np.shape(rows))

        def evaluate(x):
            f = sol.eval(x)
            return np.stack([f[order], f[order + 1] * L, f[order + 2] * L * L])

        return evaluate

    return for_rows


def operating_points_batch(
    bm: BeamModel,
    quasistatic_hz: float = QUASISTATIC_HZ,
    displacement_window: tuple[float, float] = DISPLACEMENT_WINDOW,
    slope_window: tuple[float, float] = SLOPE_WINDOW,
    grid_points: int = GRID_POINTS,
) -> list[OperatingPoints]:
    """Resonance and the four operating points of Table 1 for every batch entry of ``bm``.

    D-NS = min |z| in ``displacement_window`` and S-NS = min |z′| in ``slope_window`` at f_CR
    (at |ω*|/2π for an overdamped mode, which has no peak) under the piezo drive; D-ESBS and S-ESBS the same under the body-electrostatic load at
    ``quasistatic_hz``. Fields are sampled on ``grid_points`` intervals (plus x_c and the window
    edges) and every minimum is refined with the closed-form derivatives (:func:`find_minima`).
    """
    dwin = _check_window("displacement_window", displacement_window)
    swin = _check_window("slope_window", slope_window)
    qs = float(quasistatic_hz)
    if not (math.isfinite(qs) and qs > 0):
        raise ParameterError(f"quasistatic_hz must be a positive frequency, got {quasistatic_hz!r}")
    bm.check_frequencies(2 * np.pi * np.array([qs]))
    res = resonances(bm)
    nb = len(res)
    fcr = np.array([r.natural_frequency for r in res])  # |ω*|/2π where Q < 1/√2 (no peak)
    xc = bm.layout.contact
    grid = np.unique(np.concatenate([np.linspace(0.0, 1.0, grid_points + 1), [xc], dwin, swin]))
    om_r = 2 * np.pi * fcr
    om_q = np.full(nb, 2 * np.pi * qs)
    # fields on the grid: resonance (piezo) and quasistatic (electrostatic), orders 0 and 1
    fr = bm.fields(om_r[:, None] if nb > 1 else om_r, grid, PIEZO_UNIT[None], orders=(0, 1))
    fq = bm.fields(om_q[:, None] if nb > 1 else om_q[:1], grid, ES_UNIT[None], orders=(0, 1))

    def rows(a):  # (nb, [1,] 1, nx) -> (nb, nx)
        return np.abs(a).reshape(nb, -1)

    zr, sr, zq, sq = rows(fr[0]), rows(fr[1]), rows(fq[0]), rows(fq[1])
    om_r_b = om_r if nb > 1 else om_r[0]
    om_q_b = om_q if nb > 1 else om_q[0]
    results = {}
    for key, vals, om, amps, order, win, kink in (
        ("d_ns", zr, om_r_b, PIEZO_UNIT, 0, dwin, None),
        ("s_ns", sr, om_r_b, PIEZO_UNIT, 1, swin, xc),
        ("d_esbs", zq, om_q_b, ES_UNIT, 0, dwin, None),
        ("s_esbs", sq, om_q_b, ES_UNIT, 1, swin, xc),
    ):
        results[key] = find_minima(grid, vals, win, field=_beam_field(bm, om, amps, order), kink=kink)
    reb = rebound(zr)
    L = bm.probe.length
    return [
        OperatingPoints(model=bm.model, tip_model=bm.tip_model, resonance=res[i], contact_x_over_l=xc,
                        rebound=float(reb[i]), quasistatic_hz=qs,
                        **{k: NullPoint.at(m.x[i], m.depth[i], m.kind[i], L) for k, m in results.items()})
        for i in range(nb)
    ]
