"""Strong-form collocation reference (``scipy.integrate.solve_bvp``).

Nondimensionalisation: xi = x/L, zeta = z/z0, state Y = (zeta, zeta', zeta'',
zeta''') (xi-derivatives), so zeta'''' = Lam zeta + Q(xi) with
Lam = alpha^4 L^4 and Q = q L^4 / (EI z0).  Segment 1 (x = t x_c) and segment 2
(x = x_c + t dx) share t in [0, 1]; complex -> real/imag gives 16 real
states.  Boundary conditions (S10), with EI[[U,X],[X,T]] = contact_matrix and
EI(-R_F, R_M) = contact_load:

    zeta(0) = u0/z0, zeta'(0) = 0,        zeta, zeta' continuous at x_c,
    z''(x_c-) - z''(x_c+) + T z' + X z = R_M,
    z'''(x_c-) - z'''(x_c+) - U z - X z' = R_F,    z''(L) = z'''(L) = 0.

For delta_x = 0 one segment with the terminal conditions at L is used.
The problem is linear; it is solved twice, the second time with z0 rescaled
to the peak of the first solution, so that solve_bvp's (effectively
absolute) tolerance is relative to the field amplitude.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_bvp

from .beam_spec import BeamSpec


class BVPSolution:
    """Callable x -> (z, dz) in SI units; ``.sol`` is the raw solve_bvp result."""

    def __init__(self, spec, sol, z0, sig, two):
        self.spec, self.sol, self.z0, self.sig, self.two = spec, sol, z0, sig, two

    def derivatives(self, x):
        """SI array (4, n): z and its first three x-derivatives (x_c from segment 1)."""
        sp = self.spec
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.empty((4,) + x.shape, complex)
        left = x <= sp.x_c if self.two else np.ones(x.shape, bool)
        scale = self.z0 * (self.sig / sp.L) ** np.arange(4.0)
        for mask, t, j in ((left, x / sp.x_c, 0),
                           (~left, (x - sp.x_c) / max(sp.delta_x, 1e-300), 1)):
            if mask.any():
                Y = self.sol.sol(t[mask])
                out[:, mask] = scale[:, None] * (Y[8*j:8*j+4] + 1j * Y[8*j+4:8*j+8])
        return out

    def __call__(self, x):
        d = self.derivatives(x)
        return d[0], d[1]


def bvp_solve(spec: BeamSpec, omega: float, tol: float = 1e-9,
              n_init: int = 101, max_nodes: int = 200_000) -> BVPSolution:
    sp, L, EI = spec, spec.L, spec.EI
    Lam = sp.alpha4(omega) * L**4
    Kc = sp.contact_matrix(omega) / EI
    U, X, T = Kc[0, 0], Kc[0, 1], Kc[1, 1]
    Fc = sp.contact_load(omega) / EI
    R_F, R_M = -Fc[0], Fc[1]
    two = sp.delta_x > 0
    a, b = sp.x_c / L, sp.delta_x / L
    segs = [(a, 0.0, False)] + ([(b, a, True)] if two else [])   # (scale, xi0, overhang)

    # balanced state: s_k = zeta^(k) / sig^k, sig ~ |Lam|^(1/4) (wavenumber * L)
    sig = max(1.0, abs(Lam) ** 0.25)
    pw = sig ** np.arange(4.0)

    def solve(z0, guess_t, guess_y, tol_):
        def rhs(t, y):
            out = np.empty_like(y)
            for j, (sc, xi0, over) in enumerate(segs):
                Yc = y[8*j:8*j+4] + 1j * y[8*j+4:8*j+8]
                q = sp.q((xi0 + sc * t) * L, overhang=over) * L**4 / (EI * z0)
                d = sc * np.vstack([sig * Yc[1], sig * Yc[2], sig * Yc[3],
                                    (Lam * Yc[0] + q) / sig**3])
                out[8*j:8*j+4], out[8*j+4:8*j+8] = d.real, d.imag
            return out

        def bc(ya, yb):
            C = lambda y, j: pw * (y[8*j:8*j+4] + 1j * y[8*j+4:8*j+8])
            A1, B1 = C(ya, 0), C(yb, 0)
            r = [A1[0] - sp.u0 / z0, A1[1]]
            if two:
                A2, B2 = C(ya, 1), C(yb, 1)
                zc, tc = B1[0], B1[1]
                r += [B1[0] - A2[0], B1[1] - A2[1],
                      B1[2] - A2[2] + T * L * tc + X * L**2 * zc - R_M * L**2 / z0,
                      B1[3] - A2[3] - U * L**3 * zc - X * L**2 * tc - R_F * L**3 / z0,
                      B2[2], B2[3]]
            else:
                zc, tc = B1[0], B1[1]
                r += [B1[2] + T * L * tc + X * L**2 * zc - R_M * L**2 / z0,
                      B1[3] - U * L**3 * zc - X * L**2 * tc - R_F * L**3 / z0]
            r = np.array(r, complex)
            return np.concatenate([r.real, r.imag])

        res = solve_bvp(rhs, bc, guess_t, guess_y, tol=tol_, bc_tol=tol_,
                        max_nodes=max_nodes)
        if not res.success:
            raise RuntimeError(f"solve_bvp failed: {res.message}")
        return res

    # first pass: z0 from the forcing magnitudes
    qmax = 0.0
    if sp.has_load:
        xs = np.linspace(0, L, 201)
        qmax = max(np.abs(sp.q(xs[xs <= sp.x_c])).max(),
                   np.abs(sp.q(xs[xs > sp.x_c], True)).max() if two else 0.0)
    z0 = max(abs(sp.u0), abs(R_M) * L**2, abs(R_F) * L**3, qmax * L**4 / EI) or 1.0
    t = np.linspace(0, 1, n_init)
    ny = 8 * len(segs)
    res = solve(z0, t, np.zeros((ny, t.size)), 1e-6)
    peak = np.abs(res.y[0::8][:1] + 1j * res.y[4::8][:1]).max()
    if two:
        peak = max(peak, np.abs(res.y[8] + 1j * res.y[12]).max())
    if peak > 0:
        res = solve(z0 * peak, res.x, res.y / peak, tol)
        z0 *= peak
    return BVPSolution(sp, res, z0, sig, two)


def bvp_min_position(spec: BeamSpec, omega: float, window=None, quantity="z",
                     tol: float = 1e-9) -> float:
    """Independent counterpart of ``hermite_fe.fe_min_position``."""
    from .hermite_fe import min_position   # generic grid + brentq helper only
    sol = bvp_solve(spec, omega, tol=tol)
    x0, x1 = window if window is not None else (0.0, spec.L)
    k = {"z": 0, "dz": 1}[quantity]
    return min_position(lambda x: tuple(sol.derivatives(x)[k:k + 2]), x0, x1)
