"""Entire-function series used by the closed-form solver (internal).

With λ = (αL)⁴ and x measured in units of L, the initial-value ("Krylov") solutions of
z'''' = λ z are S_i(x) = Σ_n λⁿ x^(4n+i−1)/(4n+i−1)! (S_i^(j)(0) = δ_{i−1,j}), and the particular
solution of z'''' = λ z + f with zero initial data is P(x) = Σ_n λⁿ M_(4n+3)(x), where
M_m(x) = ∫_{x0}^{x} (x−s)^m/m! f(s) ds. Both are entire in λ, so they are exact at low frequency
(no cosh−cos cancellation) and analytic for complex-frequency root finding. Their terms are all of
one sign for real λ, so the sums are accurate; the only loss is the usual e^{|α|L} cancellation of
a clamped beam's growing and decaying parts, ~1e-11 at the third contact mode.

Where only a few positions are needed per frequency, :func:`krylov` evaluates S₁..S₄ in closed
form (cosh, cos, sinh, sin of αx through two complex exponentials), which costs the same at every
frequency; below |αx| = :data:`SERIES_BELOW`, where cosh − cos and sinh − sin cancel, it sums the
series instead. Field maps on many positions keep the series (two real matrix products).
"""

from __future__ import annotations

import functools
from bisect import bisect_left
from math import lgamma, log

import numpy as np

#: Largest |α|L accepted; beyond it the e^{|α|L} cancellation exceeds ~1e-8 of the field scale.
MAX_ALPHA_L = 20.0

# Gauss–Legendre rule on [0, 1] written as (u, w): s = x0 + h (1 − u) so that x − s = h u.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(96)
_GL_U = (1.0 - _GL_NODES) / 2.0
_GL_W = _GL_WEIGHTS / 2.0


def n_terms(s_max: float, tol: float = 1e-18) -> int:
    """Number of λ-series terms so that the first dropped term is below ``tol`` (s = |α|x)."""
    if s_max <= 1e-300:
        return 2
    ls = log(s_max)
    log_tol = log(tol)
    # start from the tabulated bound (the stopping values log s_n grow with n), then check exactly
    n = 2 + bisect_left(_LOG_S_STOP, ls) if tol == 1e-18 else 2
    if tol == 1e-18 and 3 <= n < len(_LOG_S_STOP) and _LOG_S_STOP[n - 3] + 1e-9 < ls <= _LOG_S_STOP[n - 2] - 1e-9:
        return n + 1  # clear of both tabulated bounds: the checks below would not move n
    while n > 2 and not 4 * (n - 1) * ls - lgamma(4 * (n - 1) + 1.0) > log_tol:
        n -= 1
    while 4 * n * ls - lgamma(4 * n + 1.0) > log_tol:
        n += 1
    return n + 1


#: log s_n below which n_terms stops at n (n = 2, 3, …) for the default tolerance 1e-18.
_LOG_S_STOP = [(log(1e-18) + lgamma(4 * n + 1.0)) / (4 * n) for n in range(2, 400)]


#: Below this |α|x the closed-form S₃, S₄ lose digits to cancellation (cosh s − cos s ≈ s²,
#: sinh s − sin s ≈ s³/3, relative error ~ 6ε/|s|²): the series is summed there instead.
SERIES_BELOW = 1.0
#: Series terms summed below SERIES_BELOW: the first dropped term is |s|²⁴/24! < 2e-24.
_SMALL_TERMS = 6
_INV_FACT = np.array([[1.0 / np.prod(np.arange(1.0, 4 * k + i + 1)) for k in range(_SMALL_TERMS)] for i in range(4)])


def fourth_root(lam: np.ndarray) -> np.ndarray:
    """α L = λ^(1/4) (principal root; two square roots are cheaper than a complex power)."""
    return np.sqrt(np.sqrt(np.asarray(lam, complex)))


def krylov(lam: np.ndarray, x: np.ndarray, alpha: np.ndarray | None = None) -> np.ndarray:
    """S₁..S₄(x) of z⁗ = λ z (x in units of L, λ = (αL)⁴ complex), shape (4,) + broadcast(λ, x).

    Closed form S₁ = (cosh s + cos s)/2, S₂ = (sinh s + sin s)/(2α), S₃ = (cosh s − cos s)/(2α²),
    S₄ = (sinh s − sin s)/(2α³) with s = αx (any fourth root α: the S_i depend on α⁴ only); the
    series Σₙ μⁿ x^(i−1)/(4n+i−1)!, μ = λx⁴, where |s| < :data:`SERIES_BELOW`. Derivatives follow
    from S_i′ = S_(i−1), S₁′ = λ S₄. ``alpha`` = :func:`fourth_root` (λ) when already known.
    """
    if alpha is None:
        alpha = fourth_root(lam)
    lam, x, alpha = np.broadcast_arrays(np.asarray(lam, complex), np.asarray(x, float), alpha)
    s = alpha * x
    out = np.empty((4,) + s.shape, complex)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ep = np.exp(s)
        ip = np.exp(1j * s)
        em, im = 1.0 / ep, 1.0 / ip
        ch2, cs2 = ep + em, ip + im  # 2 cosh s, 2 cos s
        sh2, sn2 = ep - em, -1j * (ip - im)  # 2 sinh s, 2 sin s
        a4 = 4.0 * alpha
        out[0] = 0.25 * (ch2 + cs2)
        out[1] = (sh2 + sn2) / a4
        a4 = a4 * alpha
        out[2] = (ch2 - cs2) / a4
        out[3] = (sh2 - sn2) / (a4 * alpha)
    small = np.abs(s) < SERIES_BELOW
    if np.any(small):
        xs = x[small]
        sums = lambda_powers(lam[small] * xs**4, _SMALL_TERMS) @ _INV_FACT.T  # (n_small, 4): Σ μⁿ/(4n+i−1)!
        xp = np.stack([np.ones_like(xs), xs, xs * xs, xs**3], axis=-1)
        out[:, small] = (sums * xp).T
    return out


def krylov_derivative(k: np.ndarray, lam: np.ndarray, i: int, j: int) -> np.ndarray:
    """d^j S_(i+1)/dx^j from :func:`krylov` values ``k`` (i = 0..3): S_(i+1−j), times λ when i < j."""
    return k[i - j] if j <= i else lam * k[i - j + 4]


def power_table(x: np.ndarray, m_max: int) -> np.ndarray:
    """Π_m(x) = x^m/m! for m = 0..m_max, shape (m_max+1, len(x))."""
    x = np.asarray(x, float)
    out = np.empty((m_max + 1, x.size))
    out[0] = 1.0
    with np.errstate(under="ignore"):
        np.cumprod(x[None, :] / np.arange(1.0, m_max + 1)[:, None], axis=0, out=out[1:])
    return out


def moment_table(f, x0: float, x: np.ndarray, m_max: int) -> np.ndarray:
    """M_m(x) = ∫_{x0}^{x} (x−s)^m/m! f(s) ds for m = 0..m_max, shape (m_max+1, len(x)).

    96-point Gauss–Legendre on each [x0, x]: exact for the polynomial factor up to m ≈ 150 and
    converging geometrically for the load 1/d(x)², whose pole lies beyond the free end.
    """
    x = np.asarray(x, float)
    h = x - x0  # (nx,)
    fw = f(x0 + h[:, None] * (1.0 - _GL_U[None, :])) * (_GL_W[None, :] * h[:, None])  # (nx, g)
    # (x − s)^m/m! = h^m/m! · u^m: M_m = h^m/m! Σ_g fw_g u_g^m, one matrix product for every order
    # (all terms of one sign: no cancellation)
    scale = np.empty((m_max + 1, x.size))  # h^m/m!
    scale[0] = 1.0
    np.cumprod(h[None, :] / np.arange(1.0, m_max + 1)[:, None], axis=0, out=scale[1:])
    with np.errstate(under="ignore"):
        return (_gl_powers(m_max) @ fw.T) * scale


@functools.cache
def _gl_powers(m_max: int) -> np.ndarray:
    """u_g^m of the Gauss–Legendre nodes for m = 0..m_max, (m_max + 1, g) (memoised per m_max, read-only)."""
    with np.errstate(under="ignore"):
        powers = _GL_U[None, :] ** np.arange(m_max + 1.0)[:, None]
    powers[powers < 1e-290] = 0.0  # no subnormals (slow in the product); their share is below 1e-290 anyway
    powers.setflags(write=False)
    return powers


#: Zero rows put in front of a table so that the index 4k + r − j (≥ −3) never needs a mask.
_PAD = 4


def pad_table(table: np.ndarray, axis: int = 0) -> np.ndarray:
    """``table`` with :data:`_PAD` zero rows in front along ``axis`` (the input of :func:`series_rows`)."""
    table = np.asarray(table, float)
    shape = list(table.shape)
    shape[axis] = _PAD
    return np.concatenate([np.zeros(shape), table], axis=axis)


def series_rows(padded: np.ndarray, r, j, n: int, axis: int = 0) -> np.ndarray:
    """Rows table[4k + r − j] for k < n along ``axis`` of a :func:`pad_table` table (zero where 4k + r − j < 0).

    These are the λ-series coefficients of the j-th x-derivative of basis function ``r`` (S_{r+1}
    for a power table, the particular solution for a moment table with r = 3) at the table's
    positions: f^(j)(x) = Σ_k λ^k table[4k + r − j](x). The one place where the basis is indexed.
    ``r`` and ``j`` may be integer arrays (broadcast together, shape B): the rows of every pair in
    one gather, the k axis of length ``n`` following B at ``axis``.
    """
    return np.take(padded, 4 * np.arange(n) + (np.asarray(r) - np.asarray(j) + _PAD)[..., None], axis=axis)


def lambda_powers(lam: np.ndarray, n: int) -> np.ndarray:
    """λ^k for k = 0..n−1 along a new last axis, shape sh + (n,) (running products, no complex pow)."""
    lam = np.asarray(lam, complex)
    out = np.empty(lam.shape + (n,), complex)
    out[..., 0] = 1.0
    out[..., 1:] = lam[..., None]
    return out.cumprod(axis=-1, out=out)


def series_sum(powers: np.ndarray, terms, orders, *, shared_positions: bool = True,
               unit: float = 1.0) -> list[np.ndarray]:
    """[Σ_terms c Σ_{k<n} λ^k table[4k + r − j](x) / unit^j for j in orders]: derivatives of a combination of basis functions.

    ``powers`` = :func:`lambda_powers` (sh + (n,)); ``terms`` is a sequence of (c, table, r) with
    an unpadded table (m, …) of :func:`power_table`/:func:`moment_table` rows; derivatives are
    taken with respect to x·``unit`` (``unit`` = L gives SI derivatives of fields on x/L). Two
    layouts of the positions, one formula:

    - ``shared_positions=True``: every entry (shape sh) is evaluated at the same nx positions;
      c has shape sh + (n_out,), table (m, nx); each result is sh + (n_out, nx), computed as two
      real matrix products (field maps);
    - ``shared_positions=False``: one position per entry; c has shape sh, table (m,) + sh; each
      result has shape sh (pointwise evaluation, refinement).
    """
    n = powers.shape[-1]
    sh = powers.shape[:-1]
    if not shared_positions:
        w = np.concatenate([c[..., None] * powers for c, _, _ in terms], axis=-1)  # sh + (n·T,)
        wr, wi = w.real, w.imag
        padded = [pad_table(np.moveaxis(table, 0, -1), axis=-1) for _, table, _ in terms]
        out = []
        for j in orders:
            rows = np.concatenate([series_rows(tab, r, j, n, axis=-1) for tab, (_, _, r) in zip(padded, terms)],
                                  axis=-1)
            out.append((np.sum(wr * rows, axis=-1) + 1j * np.sum(wi * rows, axis=-1)) / unit**j)
        return out
    n_out = terms[0][0].shape[-1]
    cmat = np.concatenate([c[..., :, None] * powers[..., None, :] for c, _, _ in terms], axis=-1)
    cmat = cmat.reshape(-1, n * len(terms))
    cr, ci = np.ascontiguousarray(cmat.real), np.ascontiguousarray(cmat.imag)
    padded = [pad_table(table) for _, table, _ in terms]
    out = []
    for j in orders:
        tmat = np.concatenate([series_rows(tab, r, j, n) for tab, (_, _, r) in zip(padded, terms)], axis=0) / unit**j
        res = np.empty((cr.shape[0], tmat.shape[1]), complex)
        res.real = cr @ tmat
        res.imag = ci @ tmat
        out.append(res.reshape(sh + (n_out, tmat.shape[1])))
    return out
