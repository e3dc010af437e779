"""Beam inputs and contact algebra for the reference solvers (SI units).

Conventions (e^{i w t}):  EI z'''' = mu (w^2 - i g w) z + q(x)            (S1)
Generalised contact quantities act on the (z, z') DOFs of the tip node x_c:

* ``contact_matrix(w)`` = EI [[U, X], [X, T]]   (S6-S8, incl. tip mass)
* ``contact_load(w)``   = EI (-R_F, R_M)          (S9)

so that the weak form reads  a(z, v) - lam m(z, v) + v_c^T Kc z_c = (q, v) + v_c^T f_c.
(Integration by parts of int EI z'''' v gives the boundary terms
EI[z''' v - z'' v'], hence the jump conditions of S10 turn into +EI*U... on the
stiffness side and -EI R_F / +EI R_M on the load side.)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

EPS0 = 8.8541878128e-12          # vacuum permittivity, F/m
BETA1_FREE = 1.87510407          # first clamped-free root of 1 + cos b cosh b = 0
BETA1_PINNED = 3.92660231        # first clamped-pinned root of tan b = tanh b


@dataclass(frozen=True)
class BeamSpec:
    L: float                     # lever length (m)
    EI: float                    # flexural rigidity (N m^2)
    m: float                     # total lever mass (kg); mu = m / L
    g: float = 0.0               # air damping (1/s)
    delta_x: float = 0.0         # tip setback, x_c = L - delta_x
    H: float = 0.0               # tip height (m)
    phi: float = 0.0             # lever tilt (rad)
    psi: float = 0.0             # sample slope (rad)
    m_T: float = 0.0             # tip mass (kg)
    k1: float = 0.0              # normal contact stiffness (N/m)
    k2: float = 0.0              # lateral contact stiffness (N/m)
    c1: float = 0.0              # normal contact damping (N s/m)
    c2: float = 0.0              # lateral contact damping (N s/m)
    d1: complex = 0.0            # normal sample displacement amplitude (m)
    d2: complex = 0.0            # lateral sample displacement amplitude (m)
    f0: complex = 0.0            # force applied along the contact normal (N)
    u0: complex = 0.0            # base (clamp) displacement (m), z absolute
    w: float = 0.0               # lever width (m)
    w_oh_ratio: float = 1.0      # width ratio of the overhang (x_c, L]
    eps_r: float = 1.0           # relative permittivity
    vac_dv: float = 0.0          # V_AC * Delta V (V^2)
    cone: str | None = None      # None | "scalar" | "full"
    k_cone_lat: float = math.inf # cone lateral stiffness (scalar: k_cone)
    k_cone_ax: float = math.inf  # cone axial stiffness (full variant only)

    # ---- derived scalars -------------------------------------------------
    @property
    def x_c(self) -> float:
        return self.L - self.delta_x

    @property
    def mu(self) -> float:
        return self.m / self.L

    @property
    def theta(self) -> float:
        return self.phi + self.psi

    def lam(self, omega: float) -> complex:
        """omega^2 - i g omega (damped inertia factor)."""
        return omega * omega - 1j * self.g * omega

    def alpha4(self, omega: float) -> complex:
        """S2: alpha^4 = m / (EI L) (w^2 - i g w)  (units 1/m^4)."""
        return self.m / (self.EI * self.L) * self.lam(omega)

    def replace(self, **kw) -> "BeamSpec":
        return replace(self, **kw)

    # ---- contact ----------------------------------------------------------
    def _k12(self, omega):
        k1c = self.k1 + 1j * omega * self.c1
        k2c = self.k2 + 1j * omega * self.c2
        if self.cone == "scalar" and math.isfinite(self.k_cone_lat):
            kc = self.k_cone_lat          # series spring, safe for k2c = 0
            k2c = k2c * kc / (k2c + kc) if k2c != 0 else 0j
        return complex(k1c), complex(k2c)

    def _full_cone(self, omega):
        """Return (A, S, Kc, n, t) of the compliant-cone route (S14-S17)."""
        k1c, k2c = self._k12(omega)
        th = self.theta
        n = np.array([-math.sin(th), math.cos(th)])
        t = np.array([math.cos(th), math.sin(th)])
        Kc = k1c * np.outer(n, n) + k2c * np.outer(t, t)
        inv = lambda k: 0.0 if math.isinf(k) else 1.0 / k
        C = np.diag([inv(self.k_cone_lat), inv(self.k_cone_ax)])
        S = np.linalg.inv(np.eye(2) + Kc @ C)
        A = np.array([[0.0, self.H], [1.0, 0.0]])
        return A, S, Kc, n, t

    def tip_mass_matrix(self) -> np.ndarray:
        """Tip inertia on (z, z'): m_T at z, m_T (H/4)^2 at z'."""
        return self.m_T * np.diag([1.0, (self.H / 4) ** 2])

    def contact_matrix(self, omega: float) -> np.ndarray:
        """2x2 complex generalised stiffness on (z(x_c), z'(x_c)) incl. tip mass."""
        if self.cone == "full":
            A, S, Kc, _, _ = self._full_cone(omega)
            K = A.T @ (S @ Kc) @ A
            return K - self.lam(omega) * self.tip_mass_matrix()
        k1c, k2c = self._k12(omega)
        s, c, H, EI = math.sin(self.theta), math.cos(self.theta), self.H, self.EI
        a4L = self.alpha4(omega) * self.L * self.m_T / self.m
        T = H * H / EI * (k1c * s * s + k2c * c * c) - (H / 4) ** 2 * a4L   # S6
        X = H / EI * s * c * (k2c - k1c)                                      # S7
        U = 1 / EI * (k1c * c * c + k2c * s * s) - a4L                       # S8
        return EI * np.array([[U, X], [X, T]], dtype=complex)

    def contact_load(self, omega: float) -> np.ndarray:
        """Generalised load EI*(-R_F, R_M) on (z(x_c), z'(x_c))."""
        if self.cone == "full":
            A, S, Kc, n, t = self._full_cone(omega)
            F = Kc @ (self.d1 * n + self.d2 * t) + self.f0 * n
            return (A.T @ (S @ F)).astype(complex)
        R_M, R_F = self.moments(omega)
        return self.EI * np.array([-R_F, R_M], dtype=complex)

    def moments(self, omega: float):
        """S9 (rigid / scalar cone): (R_M, R_F)."""
        k1c, k2c = self._k12(omega)
        s, c = math.sin(self.theta), math.cos(self.theta)
        Fv = k1c * self.d1 + self.f0
        Fl = k2c * self.d2
        R_M = self.H / self.EI * (c * Fl - s * Fv)
        R_F = -1 / self.EI * (c * Fv + s * Fl)
        return R_M, R_F

    # ---- distributed electrostatic load (S4) --------------------------------
    def q(self, x, overhang=False):
        """q(x) in N/m; ``overhang`` selects w_eff = w*w_oh_ratio (x in (x_c, L])."""
        x = np.asarray(x, dtype=float)
        if self.vac_dv == 0 or self.w == 0:
            return np.zeros_like(x)
        d = self.H * math.cos(self.phi) + (self.x_c - x) * math.sin(self.phi)
        weff = self.w * (self.w_oh_ratio if overhang else 1.0)
        return -math.cos(self.phi) * EPS0 * self.eps_r * self.vac_dv * weff / d**2

    @property
    def has_load(self) -> bool:
        return self.vac_dv != 0 and self.w != 0


def multi75_spec(**kw) -> BeamSpec:
    """Multi75E-G-like lever: k = 2.8 N/m, f_free = 75 kHz, tip setback 10.9 um."""
    L, k, f_free = 225e-6, 2.8, 75e3
    EI = k * L**3 / 3
    m = BETA1_FREE**4 * EI / (L**3 * (2 * math.pi * f_free) ** 2)
    base = dict(L=L, EI=EI, m=m, g=100.0, delta_x=10.9e-6, H=12e-6,
                phi=math.radians(11.0), psi=0.0, m_T=0.0, k1=1500.0, k2=0.0,
                c1=20e-6, c2=0.0, d1=3e-12, w=28e-6, eps_r=1.0, vac_dv=0.0)
    base.update(kw)
    return BeamSpec(**base)
