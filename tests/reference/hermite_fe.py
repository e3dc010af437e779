"""Cubic-Hermite finite-element reference for the contact-resonance beam.

Discretisation: two uniform meshes, [0, x_c] and [x_c, L] (node exactly at
x_c), DOFs (z_i, z'_i), element stiffness EI/h^3*[...], consistent mass
mu h/420*[...], inertia through lam = w^2 - i g w, load by 8-point Gauss.
The contact enters at the x_c node as ``spec.contact_matrix`` /
``spec.contact_load`` (weak form of the S10 jump conditions).

Accuracy: FE nodal values carry an O(h^4) error; ``fe_solve`` solves on h and
h/2 and Richardson-extrapolates, (16 u_{h/2} - u_h)/15.  Between nodes the
field is not taken from the bare Hermite interpolant (O(h^4) in z, only
O(h^3) in z') but from an element-local correction: z = z_H + w0 with
w0'''' = alpha^4 z_H + q/EI, w0 = w0' = 0 at both element ends (solved
exactly for a polynomial fit of the RHS).  The neglected term is
O((alpha h)^4) relative to the already O(h^4) correction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from .beam_spec import BeamSpec

_GX, _GW = np.polynomial.legendre.leggauss(8)
_GX, _GW = 0.5 * (_GX + 1.0), 0.5 * _GW             # on [0, 1]
_QDEG = 7                                          # poly degree of the q fit
_FAC = np.array([math.factorial(j) / math.factorial(j + 4) for j in range(_QDEG + 1)])
_CHEB = 0.5 * (1 - np.cos(np.pi * (np.arange(_QDEG + 1) + 0.5) / (_QDEG + 1)))


def _shape(s, h):
    """Hermite shape functions N (…, 4) and dN/dx on local s in [0, 1]."""
    s, h = np.broadcast_arrays(np.asarray(s, dtype=float), h)
    N = np.stack([1 - 3 * s**2 + 2 * s**3, h * (s - 2 * s**2 + s**3),
                  3 * s**2 - 2 * s**3, h * (s**3 - s**2)], axis=-1)
    dN = np.stack([(-6 * s + 6 * s**2) / h, 1 - 4 * s + 3 * s**2,
                   (6 * s - 6 * s**2) / h, 3 * s**2 - 2 * s], axis=-1)
    return N, dN


@dataclass
class _Mesh:
    nodes: np.ndarray        # (nn,)
    h: np.ndarray            # (ne,)
    over: np.ndarray         # (ne,) bool, element lies in the overhang
    ic: int                  # node index of x_c


def _split(spec: BeamSpec, n_elements: int):
    """Element counts (n1, n2) on [0, x_c] and [x_c, L] (n2 = 0 if delta_x = 0)."""
    if not 0 < spec.x_c <= spec.L:
        raise ValueError("need 0 < x_c <= L")
    n2 = 0 if spec.delta_x == 0 else max(1, round(n_elements * spec.delta_x / spec.L))
    return max(1, n_elements - n2), n2


def _mesh(spec: BeamSpec, n1: int, n2: int) -> _Mesh:
    x1 = np.linspace(0.0, spec.x_c, n1 + 1)
    x2 = np.linspace(spec.x_c, spec.L, n2 + 1)[1:] if n2 else np.empty(0)
    nodes = np.concatenate([x1, x2])
    return _Mesh(nodes, np.diff(nodes), np.arange(n1 + n2) >= n1, n1)


def _element_matrices(h, EI, mu):
    """Stacked Hermite stiffness / consistent mass, shape (ne, 4, 4), dtype of h."""
    o, h2 = np.ones_like(h), h * h
    k = np.array([[12*o, 6*h, -12*o, 6*h], [6*h, 4*h2, -6*h, 2*h2],
                  [-12*o, -6*h, 12*o, -6*h], [6*h, 2*h2, -6*h, 4*h2]])
    m = np.array([[156*o, 22*h, 54*o, -13*h], [22*h, 4*h2, 13*h, -3*h2],
                  [54*o, 13*h, 156*o, -22*h], [-13*h, -3*h2, -22*h, 4*h2]])
    return (k * (EI / h**3)).transpose(2, 0, 1), (m * (mu * h / 420)).transpose(2, 0, 1)


def _assemble(spec: BeamSpec, mesh: _Mesh, with_load=True, dtype=np.longdouble):
    """Global K, M (dense, ``dtype``) and complex load vector f of the bare beam.

    K and M are built in extended precision: rounding of individual entries
    breaks the rigid-body null space of each element and is amplified by
    cond(K) ~ (L/h)^4; the solver uses them for iterative refinement.
    """
    nd, ne = 2 * mesh.nodes.size, mesh.h.size
    h = mesh.h.astype(dtype)
    Ke, Me = _element_matrices(h, dtype(spec.EI), dtype(spec.m) / dtype(spec.L))
    K = np.zeros((nd, nd), dtype); M = np.zeros((nd, nd), dtype)
    f = np.zeros(nd, complex)
    for e in range(ne):
        sl = slice(2 * e, 2 * e + 4)
        K[sl, sl] += Ke[e]; M[sl, sl] += Me[e]
    if with_load and spec.has_load:
        N, _ = _shape(_GX, mesh.h[:, None])                       # (ne, 8, 4)
        xg = mesh.nodes[:-1, None] + mesh.h[:, None] * _GX        # (ne, 8)
        qg = np.where(mesh.over[:, None], spec.q(xg, True), spec.q(xg, False))
        fe = mesh.h[:, None] * np.einsum("egi,g,eg->ei", N, _GW, qg)
        for e in range(ne):
            f[2 * e:2 * e + 4] += fe[e]
    return K, M, f


def _solve_nodal(spec, mesh, omega, n_refine=3):
    """Nodal DOF vector (z0, z0', z1, z1', ...) for one mesh.

    LU in double precision, residuals in extended precision (iterative
    refinement), so the result is limited by ~1e-19 (L/h)^4 instead of
    ~1e-16 (L/h)^4.
    """
    K, M, f = _assemble(spec, mesh)
    lam = spec.lam(omega)
    A = K.astype(np.clongdouble) - np.clongdouble(lam) * M
    c = slice(2 * mesh.ic, 2 * mesh.ic + 2)
    A[c, c] += spec.contact_matrix(omega)
    f[c] += spec.contact_load(omega)
    # Dirichlet clamp z(0)=u0, z'(0)=0 by lifting; symmetric DOF scaling z' -> L z'
    rhs = (f.astype(np.clongdouble) - A[:, 0] * np.clongdouble(spec.u0))[2:]
    D = np.ones(A.shape[0] - 2); D[1::2] = 1.0 / spec.L
    Af = A[2:, 2:] * (D[:, None] * D[None, :]).astype(np.longdouble)
    rhs = rhs * D.astype(np.longdouble)
    lu = sla.lu_factor(Af.astype(complex))
    y = np.zeros(rhs.shape, np.clongdouble)
    for _ in range(1 + n_refine):
        r = rhs - Af @ y
        y = y + sla.lu_solve(lu, r.astype(complex))
    u = np.zeros(A.shape[0], complex); u[0] = spec.u0
    u[2:] = D * y.astype(complex)
    return u


class FESolution:
    """Richardson-combined FE field; ``eval(x) -> (z, dz)`` (vectorised)."""

    def __init__(self, spec, omega, meshes, nodal, richardson):
        self.spec, self.omega = spec, omega
        self.meshes, self.nodal, self.richardson = meshes, nodal, richardson
        self._corr = [self._correction_coeffs(m, u) for m, u in zip(meshes, nodal)]

    @property
    def nodes(self):
        return self.meshes[-1].nodes

    def nodal_values(self):
        """(nodes, z, dz) at the coarse-mesh nodes (Richardson-combined)."""
        x = self.meshes[0].nodes
        return (x, *self.eval(x))

    def _correction_coeffs(self, mesh, u):
        """Monomial coeffs (in local s) of h^4 * (alpha^4 z_H + q/EI) per element."""
        a4, ne = self.spec.alpha4(self.omega), mesh.h.size
        coef = np.zeros((ne, _QDEG + 1), complex)
        ue = np.stack([u[0:-2:2], u[1:-2:2], u[2::2], u[3::2]], axis=1)  # (ne, 4)
        h = mesh.h
        # z_H(s) = a + b s + c s^2 + d s^3
        za, ta, zb, tb = ue.T
        coef[:, 0] = za
        coef[:, 1] = h * ta
        coef[:, 2] = -3 * za - 2 * h * ta + 3 * zb - h * tb
        coef[:, 3] = 2 * za + h * ta - 2 * zb + h * tb
        coef *= a4
        if self.spec.has_load:
            V = np.vander(_CHEB, _QDEG + 1, increasing=True)
            xs = mesh.nodes[:-1, None] + h[:, None] * _CHEB[None, :]
            qs = np.where(mesh.over[:, None], self.spec.q(xs, True), self.spec.q(xs, False))
            coef += np.linalg.solve(V, qs.T).T / self.spec.EI
        return coef * (h**4)[:, None]

    def _eval_one(self, k, x):
        """(z, z', z'') on mesh k: Hermite interpolant + element correction w0."""
        mesh, u, cf = self.meshes[k], self.nodal[k], self._corr[k]
        e = np.clip(np.searchsorted(mesh.nodes, x, side="right") - 1, 0, mesh.h.size - 1)
        h = mesh.h[e]
        s = (x - mesh.nodes[e]) / h
        N, dN = _shape(s, h)
        d2N = np.stack([(12 * s - 6) / h**2, (6 * s - 4) / h,
                        (6 - 12 * s) / h**2, (6 * s - 2) / h], axis=-1)
        ue = np.stack([u[2 * e], u[2 * e + 1], u[2 * e + 2], u[2 * e + 3]], axis=-1)
        # w0 = p(s) - p(1) (3s^2 - 2s^3) - p'(1) (s^3 - s^2),  p^(4) = h^4 r(s)
        kk = np.arange(_QDEG + 1)
        c = cf[e] * _FAC                                  # coeffs of s^(k+4)
        sp = s[:, None] ** (kk + 2)
        p = (c * sp * s[:, None] ** 2).sum(-1)
        dp = (c * (kk + 4) * sp * s[:, None]).sum(-1)
        d2p = (c * (kk + 4) * (kk + 3) * sp).sum(-1)
        p1, dp1 = c.sum(-1), (c * (kk + 4)).sum(-1)
        w0 = p - p1 * (3 * s**2 - 2 * s**3) - dp1 * (s**3 - s**2)
        dw0 = dp - p1 * (6 * s - 6 * s**2) - dp1 * (3 * s**2 - 2 * s)
        d2w0 = d2p - p1 * (6 - 12 * s) - dp1 * (6 * s - 2)
        return ((N * ue).sum(-1) + w0, (dN * ue).sum(-1) + dw0 / h,
                (d2N * ue).sum(-1) + d2w0 / h**2)

    def eval(self, x, with_curvature=False):
        """(z, z') at x (or (z, z', z'') if ``with_curvature``), Richardson-combined."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if x.min() < -1e-12 * self.spec.L or x.max() > self.spec.L * (1 + 1e-12):
            raise ValueError("x outside [0, L]")
        out = self._eval_one(-1, x)
        if self.richardson:
            out = tuple((16 * f - c) / 15 for f, c in zip(out, self._eval_one(0, x)))
        return out if with_curvature else out[:2]

    __call__ = eval


def fe_solve(spec: BeamSpec, omega: float, n_elements: int = 64,
             richardson: bool = True) -> FESolution:
    """Forced response at angular frequency ``omega`` (rad/s).

    ``n_elements`` is the coarse mesh (split between the segments in
    proportion to their length, >= 1 element each); with ``richardson`` a
    second solve on the uniformly halved mesh is combined as (16 f - c)/15.
    Measured FE-vs-BVP agreement at n_elements = 64: ~1e-12 (30-300 kHz),
    ~6e-11 (1.2 MHz) relative to max|z|, max|z'|.
    """
    n1, n2 = _split(spec, n_elements)
    meshes = [_mesh(spec, n1 * k, n2 * k) for k in ((1, 2) if richardson else (1,))]
    return FESolution(spec, omega, meshes, [_solve_nodal(spec, m, omega) for m in meshes],
                      richardson)


def min_position(field, x0, x1, n_grid=4001):
    """argmin_x |f(x)| on [x0, x1] for a vectorised ``field(x) -> (f, f')``.

    Grid search, then the root of d|f|^2/dx = 2 Re(conj(f) f') bracketed by
    the neighbouring grid points (brentq, ~machine precision in x); falls
    back to the grid point / window edge when no stationary point exists.
    """
    xs = np.linspace(x0, x1, n_grid)
    f, _ = field(xs)
    i = int(np.argmin(np.abs(f)))

    def g(x):
        fx, dfx = field(np.array([x]))
        return float(np.real(np.conj(fx[0]) * dfx[0]))

    for lo, hi in ((xs[max(i - 1, 0)], xs[i]), (xs[i], xs[min(i + 1, n_grid - 1)])):
        if lo < hi and g(lo) <= 0 <= g(hi):
            return float(brentq(g, lo, hi, xtol=1e-15 * (x1 - x0), rtol=1e-15))
    return float(xs[i])


def fe_min_position(spec: BeamSpec, omega: float, window=None, quantity="z",
                    n_elements: int = 64, n_grid: int = 4001) -> float:
    """x in ``window`` (default [0, L]) minimising |z| ("z") or |z'| ("dz")."""
    sol = fe_solve(spec, omega, n_elements)
    x0, x1 = window if window is not None else (0.0, spec.L)
    if quantity == "z":
        field = lambda x: sol.eval(x)
    elif quantity == "dz":
        field = lambda x: sol.eval(x, with_curvature=True)[1:]
    else:
        raise ValueError("quantity must be 'z' or 'dz'")
    return min_position(field, x0, x1, n_grid)


def fe_eigenfrequency(spec: BeamSpec, n: int = 1, n_elements: int = 48,
                      richardson: bool = True) -> float:
    """n-th undamped eigenfrequency in Hz (g = c1 = c2 = 0; tip mass in M).

    ``eigh`` (double) gives the eigenvector; the eigenvalue is the Rayleigh
    quotient evaluated with the extended-precision K, M (error quadratic in
    the eigenvector error), then Richardson-extrapolated (O(h^4)).
    """
    sp = spec.replace(g=0.0, c1=0.0, c2=0.0, m_T=0.0)
    Kc = sp.contact_matrix(0.0)
    if np.abs(Kc.imag).max() > 1e-12 * max(np.abs(Kc).max(), 1e-300):
        raise ValueError("contact stiffness must be real for the eigenproblem")
    Kc = 0.5 * (Kc.real + Kc.real.T)
    lams = []
    n1, n2 = _split(sp, n_elements)
    for k in ((1, 2) if richardson else (1,)):
        mesh = _mesh(sp, n1 * k, n2 * k)
        K, M, _ = _assemble(sp, mesh, with_load=False)
        c = slice(2 * mesh.ic, 2 * mesh.ic + 2)
        K[c, c] += Kc
        M[c, c] += spec.tip_mass_matrix()
        D = np.ones(K.shape[0]); D[1::2] = 1.0 / spec.L
        D = D.astype(np.longdouble)
        K = (D[:, None] * K * D)[2:, 2:]; M = (D[:, None] * M * D)[2:, 2:]
        _, v = sla.eigh(K.astype(float), M.astype(float), subset_by_index=[n - 1, n - 1])
        v = v[:, 0].astype(np.longdouble)
        lams.append(float((v @ K @ v) / (v @ M @ v)))
    lam = (16 * lams[-1] - lams[0]) / 15 if richardson else lams[0]
    return math.sqrt(lam) / (2 * math.pi)
