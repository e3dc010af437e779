"""Closed-form two-segment Euler–Bernoulli solver for models M1–M4 (Supplementary Note 1).

Inside the solver lengths are in units of L, stiffnesses in units of EI/L³ and the frequency
enters only through λ = (αL)⁴ = m L³ (ω² − i g ω)/EI (Eq. S2). Displacements stay in metres (or
metres per unit drive).

Segment 1 (clamp to contact) uses the clamped basis z = a S₃ + b S₄ (+ u₀ S₁ for base motion,
+ the particular solution of the distributed load). The overhang uses the full initial-value
basis S₁..S₄ started from the state at x_c (continuity of z and z′ built in) and unknown
z″(x_c⁺), z‴(x_c⁺). The contact enters through the moment and shear jumps of Eq. S10, the free
end through z″(L) = z‴(L) = 0: four equations in (a, b, z″(x_c⁺), z‴(x_c⁺)), solved for all
frequencies (and contacts) at once. This is the paper's 6×6 system with the two continuity rows
eliminated.

Stiff contacts (k up to 1e12 N/m) would make the two contact rows nearly parallel: a stiff normal
spring appears in both the moment and the shear condition. The contact rows are therefore written
in the frame of the contact springs (sample normal and tangent, or the cone's axes), where each
stiff direction sits in a row of its own and row equilibration turns it into an exact constraint;
no cancellation of k·ε terms can leak into the soft direction (see
:meth:`BeamModel.contact_terms`).

Models: ``m1`` tip at the free end (setback ignored); ``m2`` terminal conditions at x_c and the
cubic extrapolation S11 across the overhang; ``m3`` two-segment with a true free end; ``m4`` = m3
with a compliant cone (full 2×2 balance by default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _series as ser
from .contact import Contact, apex_frame, contact_operators
from .drive import CHANNELS, VACUUM_PERMITTIVITY
from .errors import FrequencyRangeError, ParameterError
from .probe import Probe

MODELS: tuple[str, ...] = ("m1", "m2", "m3", "m4")
#: Smallest lever–sample gap (m) for which the body-electrostatic load of Eq. S4 is evaluated.
MIN_GAP = 1e-9
N_CHANNELS = len(CHANNELS)
_ES = CHANNELS.index("electrostatic")
_U0 = CHANNELS.index("u0")
_FT = CHANNELS.index("f0_lateral")


def effective_tip_model(model: str, contact: Contact) -> str:
    """The tip model a model actually uses: ``m4`` upgrades a rigid tip to ``cone-full``."""
    if model == "m4" and contact.tip_model == "rigid":
        return "cone-full"
    return contact.tip_model


@dataclass(frozen=True)
class Layout:
    """Where the solved beam ends and how the overhang is treated, in units of L."""

    contact: float  # x_c / L of the contact in the solved beam
    overhang: float  # length of the overhang solved as a beam segment (m3/m4), else 0
    cubic: float  # length of the overhang filled by cubic extrapolation (m2), else 0

    @classmethod
    def for_model(cls, model: str, probe: Probe) -> "Layout":
        if model not in MODELS:
            raise ParameterError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
        d = probe.tip_setback / probe.length
        if model == "m1":
            return cls(1.0, 0.0, 0.0)
        if model == "m2":
            return cls(1.0 - d, 0.0, d)
        return cls(1.0 - d, d, 0.0)


class BeamModel:
    """The linear system of one probe, one model and a contact (or a batch of contact stiffnesses).

    ``normal_stiffness``/``lateral_stiffness``/``normal_damping``/``lateral_damping`` override the
    contact's values with arrays that broadcast against the frequency arrays passed to the
    methods — this is how stiffness sweeps are vectorised.
    """

    def __init__(
        self,
        probe: Probe,
        contact: Contact,
        model: str = "m3",
        overhang_width_ratio: float = 1.0,
        *,
        normal_stiffness: np.ndarray | float | None = None,
        lateral_stiffness: np.ndarray | float | None = None,
        normal_damping: np.ndarray | float | None = None,
        lateral_damping: np.ndarray | float | None = None,
    ) -> None:
        self.probe = probe
        self.contact = contact
        self.model = model
        self.layout = Layout.for_model(model, probe)
        self.tip_model = effective_tip_model(model, contact)
        L = probe.length
        ei = probe.flexural_rigidity
        self.stiffness_unit = ei / L**3  # N/m
        self.lam_scale = probe.lever_mass * L**3 / ei  # λ = lam_scale (ω² − i g ω)
        self.g = probe.air_damping
        self.h = probe.tip_height / L
        self.theta = probe.tilt + contact.sample_slope
        self.tip_mass_ratio = probe.tip_mass / probe.lever_mass
        self.force_unit = L**3 / ei  # metres of deflection per newton, in scaled equations
        self.overhang_width_ratio = float(overhang_width_ratio)

        def arr(v, default):
            return np.asarray(default if v is None else v, float)

        self.k1 = arr(normal_stiffness, contact.normal_stiffness)
        self.k2 = arr(lateral_stiffness, contact.k2)
        self.c1 = arr(normal_damping, contact.normal_damping)
        self.c2 = arr(lateral_damping, contact.lateral_damping)
        for name, a in (("normal_stiffness", self.k1), ("lateral_stiffness", self.k2),
                        ("normal_damping", self.c1), ("lateral_damping", self.c2)):
            if a.size and (not np.all(np.isfinite(a)) or np.any(a < 0)):
                raise ParameterError(f"{name} must be finite and ≥ 0 for every batch entry")

        # distributed electrostatic load per unit εr·V_AC·ΔV, scaled: f̂ = q L⁴/EI (metres per V²)
        xc_load = self.layout.contact if model != "m1" else 1.0
        phi = probe.tilt
        a0 = self.h * math.cos(phi)
        b0 = math.sin(phi)
        self._gap_min = min(a0 + xc_load * b0, a0 + (xc_load - (1.0 if model != "m2" else xc_load)) * b0)
        coef = -math.cos(phi) * VACUUM_PERMITTIVITY * probe.width * L**4 / ei / L**2

        def load1(x):
            return coef / (a0 + (xc_load - x) * b0) ** 2

        def load2(xi):
            return self.overhang_width_ratio * coef / (a0 + (-xi) * b0) ** 2

        self._load1, self._load2 = load1, load2
        self.n_max = ser.n_terms(ser.MAX_ALPHA_L)
        m_max = 4 * self.n_max + 3
        xc = np.array([self.layout.contact])
        dx = np.array([self.layout.overhang])
        self._pi_c = ser.power_table(xc, m_max)
        self._pi_d = ser.power_table(dx, m_max)
        if self._gap_min * L >= MIN_GAP:
            self._mom_c = ser.moment_table(load1, 0.0, xc, m_max)
            self._mom_d = ser.moment_table(lambda xi: load2(xi), 0.0, dx, m_max)
        else:
            self._mom_c = np.zeros_like(self._pi_c)
            self._mom_d = np.zeros_like(self._pi_d)
        # boundary values are Σ_k λ^k B[k, col]: one small matrix product per call
        cols = []
        for j in range(4):
            cols += [(self._pi_c, 2 - j), (self._pi_c, 3 - j), (self._pi_c, -j), (self._mom_c, 3 - j)]
        for j in (2, 3):
            cols += [(self._pi_d, i - j) for i in range(4)] + [(self._mom_d, 3 - j)]
        k = np.arange(self.n_max)
        self._bc_matrix = np.stack(
            [np.where(4 * k + r >= 0, tab[np.clip(4 * k + r, 0, None), 0], 0.0) for tab, r in cols], axis=1)

    # -- frequency handling ------------------------------------------------------------------
    def lam(self, omega: np.ndarray) -> np.ndarray:
        """λ = (αL)⁴ for angular frequency ω (complex ω allowed)."""
        omega = np.asarray(omega)
        return self.lam_scale * (omega**2 - 1j * self.g * omega)

    def check_frequencies(self, omega: np.ndarray) -> None:
        """Raise a clear error for empty, non-finite, non-positive or too-high frequencies."""
        omega = np.asarray(omega)
        if omega.size == 0:
            raise ParameterError("frequencies must not be empty")
        if not np.all(np.isfinite(omega)):
            raise ParameterError("frequencies must be finite (got NaN or inf)")
        if np.any(np.real(omega) <= 0):
            raise ParameterError("frequencies must be > 0 Hz")
        with np.errstate(over="ignore", invalid="ignore"):
            s = np.max(np.abs(self.lam(omega))) ** 0.25
        if not np.isfinite(s) or s > ser.MAX_ALPHA_L:
            f_max = self.max_frequency()
            raise FrequencyRangeError(
                f"frequency {np.max(np.abs(omega)) / (2 * math.pi):.6g} Hz is above the validated range "
                f"of the closed-form solver for this probe (≤ {f_max:.6g} Hz, |α|L ≤ {ser.MAX_ALPHA_L:g})"
            )

    def max_frequency(self) -> float:
        """Highest frequency (Hz) accepted, where |α|L = MAX_ALPHA_L."""
        lam_max = ser.MAX_ALPHA_L**4 / self.lam_scale
        # |ω² − i g ω| = lam_max  ->  ω⁴ + g² ω² − lam_max² = 0
        w2 = (-self.g**2 + math.sqrt(self.g**4 + 4 * lam_max**2)) / 2
        return math.sqrt(w2) / (2 * math.pi)

    def _require_load(self, amplitudes: np.ndarray) -> None:
        if self._gap_min * self.probe.length < MIN_GAP and np.any(np.asarray(amplitudes)[..., _ES] != 0):
            raise ParameterError(
                f"the electrostatic load needs a lever–sample gap d(x) = H cos φ + (x_c − x) sin φ of at least "
                f"{MIN_GAP * 1e9:g} nm everywhere on the lever (smallest here: {self._gap_min * self.probe.length:.3g} m); "
                "increase tip_height or reduce tilt/tip_setback"
            )

    def _batch(self, a: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Align a 1-D contact batch array with the leading axis of ``omega``."""
        if a.ndim == 1 and omega.ndim > 1:
            return a.reshape((-1,) + (1,) * (omega.ndim - 1))
        return a

    # -- contact -----------------------------------------------------------------------------
    def contact_terms(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact jump conditions in a frame that keeps stiff directions in rows of their own.

        The jump conditions of Eq. S10 read J + Aᵀ K_eff A q = Aᵀ D (J = (−Δz‴, Δz″), q =
        (z, z′) at x_c, D the apex drive). They are returned multiplied by a constant 2×2 matrix
        P, as P J + Kq q = Dq, with Kq (…,2,2) and Dq (…,2,5) per unit drive channel (metres).

        - rigid / cone-scalar: P = Rᵀ A⁻ᵀ with R = [n t], so Kq rows are k1c (A ᵀn)ᵀ and
          k2c (Aᵀt)ᵀ exactly — a stiff normal spring never leaks into the tangential row;
        - cone-full: P = A⁻ᵀ (lever frame), Kq = K_eff A, where only one row can be large;
        - tip height ≈ 0: P = I, Kq = Aᵀ K_eff A (the rotational terms vanish).
        """
        omega = np.asarray(omega)
        su = self.stiffness_unit
        b = self._batch
        k1c = (b(self.k1, omega) + 1j * omega * b(self.c1, omega)) / su
        k2c = (b(self.k2, omega) + 1j * omega * b(self.c2, omega)) / su
        k1c, k2c = np.broadcast_arrays(k1c, k2c)
        sh = k1c.shape
        c = self.contact
        h = self.h
        tip = self.tip_model
        if tip == "cone-full" and math.isinf(c.cone_lateral_stiffness) and math.isinf(c.cone_axial_stiffness):
            tip = "rigid"
        if tip == "cone-scalar" and math.isfinite(c.cone_lateral_stiffness):
            kc = c.cone_lateral_stiffness / su
            with np.errstate(invalid="ignore", divide="ignore"):
                k2c = np.where(k2c == 0, 0.0, k2c * kc / (k2c + kc))
        n, t = apex_frame(self.theta)
        kq = np.zeros(sh + (2, 2), complex)
        dq = np.zeros(sh + (2, N_CHANNELS), complex)
        if h < 1e-6 or tip == "cone-full":
            cl = su / c.cone_lateral_stiffness if tip == "cone-full" else 0.0
            ca = su / c.cone_axial_stiffness if tip == "cone-full" else 0.0
            keff, s_op, _, _ = contact_operators(k1c, k2c, self.theta, "cone-full", cl, ca, math.inf)
            apex = np.zeros(sh + (2, N_CHANNELS), complex)
            apex[..., :, 0] = keff @ n
            apex[..., :, 1] = keff @ t
            apex[..., :, 2] = (s_op @ n) * self.force_unit
            apex[..., :, _FT] = (s_op @ t) * self.force_unit
        if h < 1e-6:
            p_mat = np.eye(2)
            kq[..., 0, 0] = keff[..., 1, 1]
            kq[..., 0, 1] = kq[..., 1, 0] = h * keff[..., 0, 1]
            kq[..., 1, 1] = h * h * keff[..., 0, 0]
            dq[..., 0, :] = apex[..., 1, :]
            dq[..., 1, :] = h * apex[..., 0, :]
        elif tip == "cone-full":
            p_mat = np.array([[0.0, 1.0 / h], [1.0, 0.0]])
            kq[..., :, 0] = keff[..., :, 1]
            kq[..., :, 1] = h * keff[..., :, 0]
            dq[...] = apex
        else:
            a_inv_t = np.array([[0.0, 1.0 / h], [1.0, 0.0]])
            p_mat = np.stack([n, t]) @ a_inv_t
            for row, (vec, kk) in enumerate(((n, k1c), (t, k2c))):
                kq[..., row, 0] = kk * vec[1]
                kq[..., row, 1] = kk * h * vec[0]
            dq[..., 0, 0] = k1c
            dq[..., 1, 1] = k2c
            dq[..., 0, 2] = self.force_unit
            dq[..., 1, _FT] = self.force_unit
        if self.tip_mass_ratio:
            lam = np.broadcast_to(self.lam(omega), sh)
            mass = np.zeros(sh + (2, 2), complex)
            mass[..., 0, 0] = -self.tip_mass_ratio * lam
            mass[..., 1, 1] = -(h / 4.0) ** 2 * self.tip_mass_ratio * lam
            kq = kq + p_mat @ mass
        return np.broadcast_to(p_mat, sh + (2, 2)), kq, dq

    def generalized_contact(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Aᵀ K_eff A (+ tip-mass terms) and Aᵀ D in (z, z′) coordinates, scaled (for checks)."""
        p_mat, kq, dq = self.contact_terms(omega)
        p_inv = np.linalg.inv(p_mat)
        return p_inv @ kq, p_inv @ dq

    # -- boundary values ---------------------------------------------------------------------
    def _boundary(self, lam: np.ndarray):
        """Segment values at x_c and at the free end for all derivative orders."""
        s_max = float(np.max(np.abs(lam))) ** 0.25 if lam.size else 0.0
        n = min(ser.n_terms(s_max * max(self.layout.contact, self.layout.overhang)), self.n_max)
        pw = np.cumprod(np.concatenate([np.ones(lam.shape + (1,), complex),
                                        np.broadcast_to(lam[..., None], lam.shape + (n - 1,))], axis=-1), axis=-1)
        bc = self._bc_matrix[:n]
        v = pw.real @ bc + 1j * (pw.imag @ bc)  # (sh, 26)
        phi1 = np.empty(lam.shape + (4, 2), complex)
        p1 = np.zeros(lam.shape + (4, N_CHANNELS), complex)
        for j in range(4):
            phi1[..., j, 0] = v[..., 4 * j]
            phi1[..., j, 1] = v[..., 4 * j + 1]
            p1[..., j, _U0] = v[..., 4 * j + 2]
            p1[..., j, _ES] = v[..., 4 * j + 3]
        g = np.empty(lam.shape + (2, 4), complex)
        p2 = np.zeros(lam.shape + (2, N_CHANNELS), complex)
        for row in range(2):
            base = 16 + 5 * row
            g[..., row, :] = v[..., base:base + 4]
            p2[..., row, _ES] = v[..., base + 4]
        return phi1, p1, g, p2

    def assemble(self, omega: np.ndarray, return_factor: bool = False, return_boundary: bool = False):
        """Row-equilibrated system matrix (…,4,4) and right-hand sides (…,4,5).

        Unknowns (a, b, z″(x_c⁺), z‴(x_c⁺)); with ``return_factor`` also the product of the
        positive row scales, so that det(unscaled) = det(scaled)·factor·(constant); with
        ``return_boundary`` also segment 1's values at x_c (phi1, p1), which the field
        evaluation needs again.
        """
        omega = np.asarray(omega)
        lam = self.lam(omega)
        p_mat, kq, dq = self.contact_terms(omega)
        sh = np.broadcast_shapes(lam.shape, kq.shape[:-2])
        lam = np.broadcast_to(lam, sh)
        p_mat = np.broadcast_to(p_mat, sh + (2, 2))
        kq = np.broadcast_to(kq, sh + (2, 2))
        dq = np.broadcast_to(dq, sh + (2, N_CHANNELS))
        phi1, p1, g, p2 = self._boundary(lam)
        phiq = phi1[..., 0:2, :]
        pq = p1[..., 0:2, :]
        a = np.zeros(sh + (4, 4), complex)
        r = np.zeros(sh + (4, N_CHANNELS), complex)
        # contact rows: P J + Kq q = Dq with J = (−(z1‴ − V), z1″ − M)
        jrow = np.zeros(sh + (2, 4), complex)
        jrow[..., 0, 0:2] = -phi1[..., 3, :]
        jrow[..., 1, 0:2] = phi1[..., 2, :]
        jrow[..., 0, 3] = 1.0
        jrow[..., 1, 2] = -1.0
        pj = np.stack([-p1[..., 3, :], p1[..., 2, :]], axis=-2)
        a[..., 0:2, :] = p_mat @ jrow
        a[..., 0:2, 0:2] += kq @ phiq
        r[..., 0:2, :] = dq - kq @ pq - p_mat @ pj
        # free-end rows
        a[..., 2:4, 0:2] = g[..., :, 0:2] @ phiq
        a[..., 2:4, 2:4] = g[..., :, 2:4]
        r[..., 2:4, :] = -(g[..., :, 0:2] @ pq + p2)
        scale = np.max(np.abs(a), axis=-1)
        a /= scale[..., None]
        r /= scale[..., None]
        if return_factor:
            return a, r, np.prod(scale, axis=-1)
        if return_boundary:
            return a, r, phi1, p1
        return a, r

    def solve(self, omega: np.ndarray) -> np.ndarray:
        """Unknowns (a, b, z″(x_c⁺), z‴(x_c⁺)) per unit drive channel, shape (…,4,5)."""
        a, r = self.assemble(omega)
        return np.linalg.solve(a, r)

    def _solve_with_boundary(self, omega: np.ndarray):
        """:meth:`solve` plus segment 1's values at x_c (phi1 (…,4,2), p1 (…,4,5))."""
        a, r, phi1, p1 = self.assemble(omega, return_boundary=True)
        return np.linalg.solve(a, r), phi1, p1

    def determinant(self, omega: np.ndarray, analytic: bool = False) -> np.ndarray:
        """A determinant of the system that vanishes exactly at the eigenfrequencies.

        By default it is det(unscaled system) times a positive factor: continuous, and for real
        (undamped) problems real with a sign change at each simple eigenfrequency. With
        ``analytic=True`` the positive factor is removed so the result is analytic in complex ω
        (for complex-eigenvalue iteration).
        """
        a, _, factor = self.assemble(omega, return_factor=True)
        d = np.linalg.det(a)
        return d * factor if analytic else d

    # -- fields ------------------------------------------------------------------------------
    def point_fields(self, omega: np.ndarray, x_over_l: np.ndarray, amplitudes: np.ndarray) -> np.ndarray:
        """z, z′, z″, z‴ (SI) elementwise: one position per frequency (and per batch entry).

        ``omega`` and ``x_over_l`` broadcast to a common shape ``sh``; ``amplitudes`` is (5,) or
        sh + (5,). Returns an array of shape (4,) + sh. Used for resonance peaks and refinement.
        """
        return self.pointwise(omega, amplitudes, np.shape(x_over_l)).eval(x_over_l)

    def pointwise(self, omega: np.ndarray, amplitudes: np.ndarray, x_shape: tuple = ()) -> "PointSolution":
        """Solve once at ``omega`` and return an evaluator of the fields at varying positions."""
        omega = np.asarray(omega)
        amps = np.asarray(amplitudes, float)
        self._require_load(amps)
        coef, phi1, p1 = self._solve_with_boundary(omega)
        sh = np.broadcast_shapes(coef.shape[:-2], x_shape, amps.shape[:-1])
        return PointSolution(self, np.broadcast_to(self.lam(omega), sh),
                             np.broadcast_to(coef, sh + coef.shape[-2:]),
                             np.broadcast_to(amps, sh + (N_CHANNELS,)),
                             np.broadcast_to(phi1, sh + phi1.shape[-2:]),
                             np.broadcast_to(p1, sh + p1.shape[-2:]))

    def fields(
        self,
        omega: np.ndarray,
        x_over_l: np.ndarray,
        amplitudes: np.ndarray,
        orders: tuple[int, ...] = (0, 1, 2, 3),
    ) -> dict[int, np.ndarray]:
        """Derivatives d^j z/dx^j (SI) at positions x/L for drives ``amplitudes`` (…out, 5).

        ``omega`` has shape ``sh`` (broadcast with the contact arrays); ``amplitudes`` is
        (n_out, 5) in :data:`CHANNELS` order. Returns {j: array of shape sh + (n_out, n_x)}.
        """
        omega = np.asarray(omega)
        amps = np.atleast_2d(np.asarray(amplitudes, float))
        self._require_load(amps)
        x = np.asarray(x_over_l, float).ravel()
        coef, phi1, p1 = self._solve_with_boundary(omega)  # (sh,4,5), (sh,4,2), (sh,4,5)
        sh = coef.shape[:-2]
        lam = np.broadcast_to(self.lam(omega), sh)
        c = coef @ amps.T  # (sh,4,n_out)
        n_out = amps.shape[0]
        e_amp = amps[:, _ES]
        u0_amp = amps[:, _U0]
        xc = self.layout.contact
        # state on the left of x_c (combined)
        left = phi1 @ c[..., 0:2, :] + p1 @ amps.T  # (sh,4,n_out): z, z', z'', z''' at x_c⁻
        seg1 = x <= xc * (1 + 1e-15)
        x1 = x[seg1]
        x2 = x[~seg1] - xc
        out = {j: np.empty(sh + (n_out, x.size), complex) for j in orders}
        L = self.probe.length
        s_max = float(np.max(np.abs(lam))) ** 0.25
        if x1.size:
            n1 = min(ser.n_terms(s_max * max(x1.max(), 1e-300)), self.n_max)
            m = 4 * n1 + 3
            pi = ser.power_table(x1, m)
            mom = ser.moment_table(self._load1, 0.0, x1, m) if np.any(e_amp) else None
            blocks = [(c[..., 0, :], pi, 2), (c[..., 1, :], pi, 3)]
            if np.any(u0_amp):
                blocks.append((np.broadcast_to(u0_amp, sh + (n_out,)), pi, 0))
            if mom is not None:
                blocks.append((np.broadcast_to(e_amp, sh + (n_out,)), mom, 3))
            for j in orders:
                out[j][..., seg1] = _series_matmul(lam, blocks, j, n1) / L**j
        if x2.size:
            if self.layout.cubic:
                z0, z1, z2, z3 = (left[..., k, :, None] for k in range(4))
                xi = x2[None, :]
                poly = {
                    0: z0 + z1 * xi + z2 * xi**2 / 2 + z3 * xi**3 / 6,
                    1: z1 + z2 * xi + z3 * xi**2 / 2,
                    2: z2 + z3 * xi,
                    3: z3 + 0 * xi,
                }
                for j in orders:
                    out[j][..., ~seg1] = poly[j] / L**j
            else:
                n2 = min(ser.n_terms(s_max * x2.max()), self.n_max)
                m = 4 * n2 + 3
                pi = ser.power_table(x2, m)
                blocks = [(left[..., 0, :], pi, 0), (left[..., 1, :], pi, 1),
                          (c[..., 2, :], pi, 2), (c[..., 3, :], pi, 3)]
                if np.any(e_amp):
                    mom = ser.moment_table(self._load2, 0.0, x2, m)
                    blocks.append((np.broadcast_to(e_amp, sh + (n_out,)), mom, 3))
                for j in orders:
                    out[j][..., ~seg1] = _series_matmul(lam, blocks, j, n2) / L**j
        return out


class PointSolution:
    """Fields of one solved system (per frequency/batch entry) at positions that may change."""

    def __init__(self, bm: BeamModel, lam: np.ndarray, coef: np.ndarray, amps: np.ndarray,
                 phi1: np.ndarray, p1: np.ndarray) -> None:
        self.bm, self.lam, self.amps = bm, lam, amps
        self.sh = lam.shape
        self.c = np.einsum("...ik,...k->...i", coef, amps)
        self.left = (np.einsum("...jk,...k->...j", phi1, self.c[..., 0:2])
                     + np.einsum("...jk,...k->...j", p1, amps))
        s_max = float(np.max(np.abs(lam))) ** 0.25 if lam.size else 0.0
        self.n = min(ser.n_terms(s_max), bm.n_max)
        self.e_amp, self.u0_amp = amps[..., _ES], amps[..., _U0]

    def eval(self, x_over_l: np.ndarray) -> np.ndarray:
        """(4,) + sh array of z, z′, z″, z‴ in SI at x/L (broadcast to sh)."""
        bm, sh, lam, c, left, n = self.bm, self.sh, self.lam, self.c, self.left, self.n
        x = np.broadcast_to(np.asarray(x_over_l, float), sh)
        xc = bm.layout.contact
        m = 4 * n + 3
        x1 = np.minimum(x, xc)
        xi = np.maximum(x - xc, 0.0)
        has_e, has_u0 = bool(np.any(self.e_amp)), bool(np.any(self.u0_amp))
        pi1 = ser.power_table(x1.ravel(), m).reshape((m + 1,) + sh)
        mom1 = ser.moment_table(bm._load1, 0.0, x1.ravel(), m).reshape((m + 1,) + sh) if has_e else None
        in_seg1 = x <= xc * (1 + 1e-15)
        need2 = not bool(np.all(in_seg1))
        if need2 and not bm.layout.cubic:
            pi2 = ser.power_table(xi.ravel(), m).reshape((m + 1,) + sh)
            mom2 = ser.moment_table(bm._load2, 0.0, xi.ravel(), m).reshape((m + 1,) + sh) if has_e else None
        out = np.empty((4,) + sh, complex)
        L = bm.probe.length
        for j in range(4):
            z1 = c[..., 0] * _hseries(lam, pi1, 2 - j, n) + c[..., 1] * _hseries(lam, pi1, 3 - j, n)
            if has_u0:
                z1 = z1 + self.u0_amp * _hseries(lam, pi1, -j, n)
            if mom1 is not None:
                z1 = z1 + self.e_amp * _hseries(lam, mom1, 3 - j, n)
            if not need2:
                out[j] = z1 / L**j
                continue
            if bm.layout.cubic:
                z2 = sum(left[..., j + k] * xi**k / math.factorial(k) for k in range(4 - j))
            else:
                z2 = (left[..., 0] * _hseries(lam, pi2, -j, n) + left[..., 1] * _hseries(lam, pi2, 1 - j, n)
                      + c[..., 2] * _hseries(lam, pi2, 2 - j, n) + c[..., 3] * _hseries(lam, pi2, 3 - j, n))
                if mom2 is not None:
                    z2 = z2 + self.e_amp * _hseries(lam, mom2, 3 - j, n)
            out[j] = np.where(in_seg1, z1, z2) / L**j
        return out


def _hseries(lam: np.ndarray, table: np.ndarray, r: int, n: int) -> np.ndarray:
    """Elementwise Σ_{k<n} λ^k table[4k + r] where table rows have the shape of λ."""
    acc = np.zeros(lam.shape, complex)
    for k in range(n - 1, -1, -1):
        acc = acc * lam
        idx = 4 * k + r
        if idx >= 0:
            acc = acc + table[idx]
    return acc


def _series_matmul(lam: np.ndarray, blocks, j: int, n: int) -> np.ndarray:
    """Σ_blocks Σ_k (λ^k c) table[4k + r − j](x) as two real matrix products.

    ``lam`` has shape sh; each block's coefficient has shape sh + (n_out,); tables are (m, nx).
    """
    sh = lam.shape
    n_out = blocks[0][0].shape[-1]
    powers = lam[..., None] ** np.arange(n)  # (sh, n)
    cols = []
    rows = []
    for coef, table, r in blocks:
        cols.append(coef[..., :, None] * powers[..., None, :])  # (sh, n_out, n)
        idx = 4 * np.arange(n) + r - j
        tab = np.where((idx >= 0)[:, None], table[np.clip(idx, 0, None)], 0.0)
        rows.append(tab)
    cmat = np.concatenate(cols, axis=-1).reshape(-1, n * len(blocks))
    tmat = np.concatenate(rows, axis=0)
    res = cmat.real @ tmat + 1j * (cmat.imag @ tmat)
    return res.reshape(sh + (n_out, tmat.shape[1]))
