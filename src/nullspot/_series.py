"""Entire-function series used by the closed-form solver (internal).

With λ = (αL)⁴ and x measured in units of L, the initial-value ("Krylov") solutions of
z'''' = λ z are S_i(x) = Σ_n λⁿ x^(4n+i−1)/(4n+i−1)! (S_i^(j)(0) = δ_{i−1,j}), and the particular
solution of z'''' = λ z + f with zero initial data is P(x) = Σ_n λⁿ M_(4n+3)(x), where
M_m(x) = ∫_{x0}^{x} (x−s)^m/m! f(s) ds. Both are entire in λ, so they are exact at low frequency
(no cosh−cos cancellation) and analytic for complex-frequency root finding. Their terms are all of
one sign for real λ, so the sums are accurate; the only loss is the usual e^{|α|L} cancellation of
a clamped beam's growing and decaying parts, ~1e-11 at the third contact mode.
"""

from __future__ import annotations

from math import exp, lgamma, log

import numpy as np

#: Largest |α|L accepted; beyond it the e^{|α|L} cancellation exceeds ~1e-8 of the field scale.
MAX_ALPHA_L = 20.0

_MAX_INDEX = 4 * 48 + 8
#: 1/m! for m = 0.._MAX_INDEX (zero where it underflows).
INV_FACTORIAL = np.array([exp(-lgamma(m + 1.0)) for m in range(_MAX_INDEX)])

# Gauss–Legendre rule on [0, 1] written as (u, w): s = x0 + h (1 − u) so that x − s = h u.
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(96)
_GL_U = (1.0 - _GL_NODES) / 2.0
_GL_W = _GL_WEIGHTS / 2.0


def n_terms(s_max: float, tol: float = 1e-18) -> int:
    """Number of λ-series terms so that the first dropped term is below ``tol`` (s = |α|x)."""
    if s_max <= 1e-300:
        return 2
    ls = log(s_max)
    n = 2
    while 4 * n * ls - lgamma(4 * n + 1.0) > log(tol):
        n += 1
    return n + 1


def power_table(x: np.ndarray, m_max: int) -> np.ndarray:
    """Π_m(x) = x^m/m! for m = 0..m_max, shape (m_max+1, len(x))."""
    x = np.asarray(x, float)
    out = np.empty((m_max + 1, x.size))
    out[0] = 1.0
    for m in range(1, m_max + 1):
        out[m] = out[m - 1] * x / m
    return out


def moment_table(f, x0: float, x: np.ndarray, m_max: int) -> np.ndarray:
    """M_m(x) = ∫_{x0}^{x} (x−s)^m/m! f(s) ds for m = 0..m_max, shape (m_max+1, len(x)).

    96-point Gauss–Legendre on each [x0, x]: exact for the polynomial factor up to m ≈ 150 and
    converging geometrically for the load 1/d(x)², whose pole lies beyond the free end.
    """
    x = np.asarray(x, float)
    h = x - x0  # (nx,)
    hu = h[:, None] * _GL_U[None, :]  # x − s at the nodes, (nx, g)
    fw = f(x0 + h[:, None] * (1.0 - _GL_U[None, :])) * (_GL_W[None, :] * h[:, None])
    out = np.empty((m_max + 1, x.size))
    term = fw.copy()
    out[0] = term.sum(axis=1)
    for m in range(1, m_max + 1):
        term *= hu / m
        out[m] = term.sum(axis=1)
    return out


def lseries(lam: np.ndarray, table: np.ndarray, r: int, n: int) -> np.ndarray:
    """Σ_{k<n} λ^k table[4k + r] (table rows with negative index count as zero).

    ``lam`` has any shape ``sh``; ``table`` is (m, nx); the result has shape sh + (nx,).
    Horner in λ: cheap when there are few x (boundary points); fields on grids use matmul.
    """
    lam = np.asarray(lam)[..., None]
    if 4 * (n - 1) + r >= table.shape[0]:
        raise IndexError("series table too short for the requested number of terms")
    acc = np.broadcast_to(table[4 * (n - 1) + r], lam.shape[:-1] + table.shape[1:]).astype(complex)
    for kk in range(n - 2, -1, -1):
        idx = 4 * kk + r
        acc = acc * lam
        if idx >= 0:
            acc = acc + table[idx]
    return acc
