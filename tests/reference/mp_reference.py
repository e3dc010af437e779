"""Extended-precision (mpmath) closed form of the two-segment beam, written the paper's way: clamped
(cosh−cos, sinh−sin) basis on segment 1, (cosh, sinh, cos, sin)(αξ) on the overhang, the 6×6
system of Eq. S10 with Bradler's T, X, U, R_M, R_F (Eqs. S6–S9), rigid tip, point drives only.
At 40 digits it is a reference for the double-precision solver's conditioning at extreme
stiffness and frequency."""

from __future__ import annotations

import mpmath as mp


def mp_fields(L, EI, m, g, xc, H, theta, k1, k2, c1, c2, d1, f0, omega, xs, dps=40):
    """z(x) (complex, metres) at positions ``xs`` (metres)."""
    with mp.workdps(dps):
        L, EI, m, g, xc, H, th = (mp.mpf(v) for v in (L, EI, m, g, xc, H, theta))
        w = mp.mpf(omega)
        a4 = m / (EI * L) * (w**2 - 1j * g * w)
        a = a4 ** mp.mpf(0.25)
        k1c, k2c = k1 + 1j * w * c1, k2 + 1j * w * c2
        s, c = mp.sin(th), mp.cos(th)
        T = H**2 / EI * (k1c * s**2 + k2c * c**2)
        X = H / EI * s * c * (k2c - k1c)
        U = 1 / EI * (k1c * c**2 + k2c * s**2)
        fv, fl = k1c * d1 + f0, 0
        RM = H / EI * (c * fl - s * fv)
        RF = -1 / EI * (c * fv + s * fl)

        def seg1(x, j):  # d^j/dx^j of (cosh−cos, sinh−sin)(αx)
            u = a * x
            ch, sh, co, si = mp.cosh(u), mp.sinh(u), mp.cos(u), mp.sin(u)
            d = [(ch - co, sh - si), (sh + si, ch - co), (ch + co, sh + si), (sh - si, ch + co)][j]
            return [v * a**j for v in d]

        def seg2(xi, j):  # d^j/dξ^j of (cosh, sinh, cos, sin)(αξ)
            u = a * xi
            ch, sh, co, si = mp.cosh(u), mp.sinh(u), mp.cos(u), mp.sin(u)
            d = [(ch, sh, co, si), (sh, ch, -si, co), (ch, sh, -co, -si), (sh, ch, si, -co)][j]
            return [v * a**j for v in d]

        dx = L - xc
        M = mp.zeros(6, 6)
        r = mp.zeros(6, 1)
        s1 = [seg1(xc, j) for j in range(4)]
        s2 = [seg2(mp.mpf(0), j) for j in range(4)]
        e2 = [seg2(dx, j) for j in range(4)]
        for j in (0, 1):  # continuity of z, z'
            M[j, 0], M[j, 1] = s1[j]
            for i in range(4):
                M[j, 2 + i] = -s2[j][i]
        # moment: z1'' − z2'' + T z' + X z = R_M ; shear: z1''' − z2''' − U z − X z' = R_F
        for col in (0, 1):
            M[2, col] = s1[2][col] + T * s1[1][col] + X * s1[0][col]
            M[3, col] = s1[3][col] - U * s1[0][col] - X * s1[1][col]
        for i in range(4):
            M[2, 2 + i] = -s2[2][i]
            M[3, 2 + i] = -s2[3][i]
            M[4, 2 + i] = e2[2][i]
            M[5, 2 + i] = e2[3][i]
        r[2], r[3] = RM, RF
        sol = mp.lu_solve(M, r)
        out = []
        for x in xs:
            x = mp.mpf(x)
            if x <= xc:
                v = sol[0] * seg1(x, 0)[0] + sol[1] * seg1(x, 0)[1]
            else:
                b = seg2(x - xc, 0)
                v = sum(sol[2 + i] * b[i] for i in range(4))
            out.append(complex(v))
        return out
