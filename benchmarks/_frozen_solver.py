"""Frozen copy of the solver before issue #13 (series basis at every frequency), for benchmarks only.

benchmarks/bench_solver.py runs it in the same process as the current solver and prints ratios.
It is nullspot/solver.py and nullspot/_series.py as of commit 8cb588a, merged into one module;
do not edit it (it is the baseline, not a second implementation).
"""

from __future__ import annotations

import sys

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


#: Zero rows put in front of a table so that the index 4k + r − j (≥ −3) never needs a mask.
_PAD = 4


def pad_table(table: np.ndarray, axis: int = 0) -> np.ndarray:
    """``table`` with :data:`_PAD` zero rows in front along ``axis`` (the input of :func:`series_rows`)."""
    table = np.asarray(table, float)
    shape = list(table.shape)
    shape[axis] = _PAD
    return np.concatenate([np.zeros(shape), table], axis=axis)


def series_rows(padded: np.ndarray, r: int, j: int, n: int, axis: int = 0) -> np.ndarray:
    """Rows table[4k + r − j] for k < n along ``axis`` of a :func:`pad_table` table (zero where 4k + r − j < 0).

    These are the λ-series coefficients of the j-th x-derivative of basis function ``r`` (S_{r+1}
    for a power table, the particular solution for a moment table with r = 3) at the table's
    positions: f^(j)(x) = Σ_k λ^k table[4k + r − j](x). The one place where the basis is indexed.
    """
    return np.take(padded, 4 * np.arange(n) + (r - j + _PAD), axis=axis)


def lambda_powers(lam: np.ndarray, n: int) -> np.ndarray:
    """λ^k for k = 0..n−1 along a new last axis, shape sh + (n,) (running products, no complex pow)."""
    lam = np.asarray(lam, complex)
    out = np.empty(lam.shape + (n,), complex)
    out[..., 0] = 1.0
    out[..., 1:] = lam[..., None]
    return np.cumprod(out, axis=-1, out=out)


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
        out.append((cr @ tmat + 1j * (ci @ tmat)).reshape(sh + (n_out, tmat.shape[1])))
    return out


# ---- solver.py ----

import math
from dataclasses import dataclass

import numpy as np

ser = sys.modules[__name__]  # the series helpers above
from nullspot.contact import Contact, apex_frame, complex_impedance, contact_operators, series_stiffness
from nullspot.drive import CHANNELS, electrostatic_line_load
from nullspot.errors import ParameterError
from nullspot.probe import Probe

MODELS: tuple[str, ...] = ("m1", "m2", "m3", "m4")


class FrequencyRangeError(ParameterError):
    """A requested frequency is outside the range where the closed-form solver is validated."""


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

        # distributed electrostatic load (Eq. S4) per unit εr·V_AC·ΔV, scaled: f̂ = q L⁴/EI (metres per V²)
        xc_load = (self.layout.contact if model != "m1" else 1.0) * L
        x_end = L if model != "m2" else xc_load
        self.min_gap = float(np.min(probe.gap(np.array([0.0, x_end]), xc_load)))
        load_scale = L**4 / ei
        width_ratio = self.overhang_width_ratio

        def load1(x):  # segment 1, x in units of L
            return load_scale * electrostatic_line_load(probe, x * L, xc_load)

        def load2(xi):  # overhang, ξ = x − x_c in units of L
            return load_scale * electrostatic_line_load(probe, xc_load + xi * L, xc_load, width_ratio)

        self._load1, self._load2 = load1, load2
        self.n_max = ser.n_terms(ser.MAX_ALPHA_L)
        m_max = 4 * self.n_max + 3
        xc = np.array([self.layout.contact])
        dx = np.array([self.layout.overhang])
        pi_c = ser.power_table(xc, m_max)
        pi_d = ser.power_table(dx, m_max)
        if self.min_gap >= MIN_GAP:
            mom_c = ser.moment_table(load1, 0.0, xc, m_max)
            mom_d = ser.moment_table(load2, 0.0, dx, m_max)
        else:
            mom_c = np.zeros_like(pi_c)
            mom_d = np.zeros_like(pi_d)
        # boundary values are Σ_k λ^k B[k, col]: one small matrix product per call. Columns: for
        # j = 0..3 at x_c⁻ S3, S4, S1 (base motion) and P1 (load); for j = 2, 3 at the free end
        # S1..S4 and P2 of the overhang
        cols = []
        for j in range(4):
            cols += [(pi_c, 2, j), (pi_c, 3, j), (pi_c, 0, j), (mom_c, 3, j)]
        for j in (2, 3):
            cols += [(pi_d, i, j) for i in range(4)] + [(mom_d, 3, j)]
        self._bc_matrix = np.stack([ser.series_rows(ser.pad_table(tab), r, j, self.n_max)[:, 0] for tab, r, j in cols],
                                   axis=1)

    # -- batches -----------------------------------------------------------------------------
    @property
    def batch_size(self) -> int:
        """Number of contact-batch entries (1 for a single contact)."""
        return int(np.broadcast(self.k1, self.k2, self.c1, self.c2).size)

    def subset(self, rows: np.ndarray) -> "BeamModel":
        """The same beam restricted to some batch entries (rows may repeat)."""
        nb = self.batch_size

        def pick(a):
            return np.broadcast_to(a, (nb,))[rows] if nb > 1 or np.ndim(a) else a

        return BeamModel(self.probe, self.contact, self.model, self.overhang_width_ratio,
                         normal_stiffness=pick(self.k1), lateral_stiffness=pick(self.k2),
                         normal_damping=pick(self.c1), lateral_damping=pick(self.c2))

    def undamped(self) -> "BeamModel":
        """The same beam (and batch) with air damping and contact dashpots removed."""
        p = self.probe.replace(air_damping=0.0)
        c = self.contact.replace(normal_damping=0.0, lateral_damping=0.0)
        return BeamModel(p, c, self.model, self.overhang_width_ratio, normal_stiffness=self.k1,
                         lateral_stiffness=self.k2, normal_damping=np.zeros_like(self.c1),
                         lateral_damping=np.zeros_like(self.c2))

    # -- frequency handling ------------------------------------------------------------------
    def lam(self, omega: np.ndarray) -> np.ndarray:
        """λ = (αL)⁴ = m L³ (ω² − i g ω)/EI for angular frequency ω (Eq. S2; complex ω allowed)."""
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
        if self.min_gap < MIN_GAP and np.any(np.asarray(amplitudes)[..., _ES] != 0):
            raise ParameterError(
                f"the electrostatic load needs a lever–sample gap d(x) = H cos φ + (x_c − x) sin φ of at least "
                f"{MIN_GAP * 1e9:g} nm everywhere on the lever (smallest here: {self.min_gap:.3g} m); "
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
        (z, z′) at x_c, D the apex drive, u = A q the apex displacement of Eq. S12). Aᵀ K_c A
        holds Bradler's T, X, U (Eqs. S6–S8, with the tip-mass terms m_T/m λ and (H/4)² m_T/m λ)
        and Aᵀ D the excitation R_M, R_F (Eq. S9); for a stiff contact the normal row becomes the
        exact constraint z(x_c) = H tan θ z′(x_c) (Eq. S13). They are returned multiplied by a constant 2×2 matrix
        P, as P J + Kq q = Dq, with Kq (…,2,2) and Dq (…,2,6) per unit drive channel (metres).

        - rigid / cone-scalar: P = Rᵀ A⁻ᵀ with R = [n t], so Kq rows are k1c (A ᵀn)ᵀ and
          k2c (Aᵀt)ᵀ exactly — a stiff normal spring never leaks into the tangential row;
        - cone-full: P = A⁻ᵀ (lever frame), Kq = K_eff A, where only one row can be large;
        - tip height ≈ 0: P = I, Kq = Aᵀ K_eff A (the rotational terms vanish).
        """
        omega = np.asarray(omega)
        su = self.stiffness_unit
        b = self._batch
        k1c = complex_impedance(b(self.k1, omega), b(self.c1, omega), omega) / su
        k2c = complex_impedance(b(self.k2, omega), b(self.c2, omega), omega) / su
        k1c, k2c = np.broadcast_arrays(k1c, k2c)
        sh = k1c.shape
        c = self.contact
        h = self.h
        tip = self.tip_model
        if tip == "cone-full" and math.isinf(c.cone_lateral_stiffness) and math.isinf(c.cone_axial_stiffness):
            tip = "rigid"
        if tip == "cone-scalar":
            k2c = series_stiffness(k2c, c.cone_lateral_stiffness / su)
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

    # -- boundary values ---------------------------------------------------------------------
    def _boundary(self, lam: np.ndarray):
        """Segment values at x_c and at the free end for all derivative orders."""
        s_max = float(np.max(np.abs(lam))) ** 0.25 if lam.size else 0.0
        n = min(ser.n_terms(s_max * max(self.layout.contact, self.layout.overhang)), self.n_max)
        pw = ser.lambda_powers(lam, n)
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

    def assemble(self, omega: np.ndarray) -> "LinearSystem":
        """The row-equilibrated contact/free-end system (Eq. S10) at angular frequencies ``omega``.

        Unknowns (a, b, z″(x_c⁺), z‴(x_c⁺)); see :class:`LinearSystem` for what is returned. With
        the contact at the free end (m1, m2) the contact rows are Bradler's terminal conditions
        (Eq. S5): a zero-length overhang carries no moment or shear.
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
        return LinearSystem(a, r, np.prod(scale, axis=-1), lam, phi1, p1)

    def solve(self, omega: np.ndarray) -> np.ndarray:
        """Unknowns (a, b, z″(x_c⁺), z‴(x_c⁺)) per unit drive channel, shape (…,4,6)."""
        return self.assemble(omega).solve()

    def determinant(self, omega: np.ndarray, analytic: bool = False) -> np.ndarray:
        """A determinant of the system that vanishes exactly at the eigenfrequencies.

        By default it is det(unscaled system) times a positive factor: continuous, and for real
        (undamped) problems real with a sign change at each simple eigenfrequency. With
        ``analytic=True`` the positive factor is removed so the result is analytic in complex ω
        (for complex-eigenvalue iteration).
        """
        system = self.assemble(omega)
        d = np.linalg.det(system.matrix)
        return d * system.row_scale if analytic else d

    # -- fields ------------------------------------------------------------------------------
    def solution(self, omega: np.ndarray, amplitudes: np.ndarray) -> "BeamSolution":
        """Solve once at ``omega`` for drives ``amplitudes`` (n_out, 6) and return the fields' evaluator.

        The result's :meth:`BeamSolution.fields` evaluates every entry on one grid of positions.
        """
        omega = np.asarray(omega)
        amps = np.atleast_2d(np.asarray(amplitudes, float))
        self._require_load(amps)
        system = self.assemble(omega)
        return BeamSolution(self, system.lam, system.solve(), system.phi1, system.p1, amps)

    def pointwise(self, omega: np.ndarray, amplitudes: np.ndarray, x_shape: tuple = ()) -> "BeamSolution":
        """Solve once at ``omega`` for positions that may change (one per entry): see :meth:`BeamSolution.eval`.

        ``amplitudes`` is (6,) or broadcasts to sh + (6,), where sh is the common shape of the
        solved entries and ``x_shape``.
        """
        omega = np.asarray(omega)
        amps = np.asarray(amplitudes, float)
        self._require_load(amps)
        system = self.assemble(omega)
        coef = system.solve()
        sh = np.broadcast_shapes(coef.shape[:-2], tuple(x_shape), amps.shape[:-1])

        def b(a, tail=2):
            return np.broadcast_to(a, sh + a.shape[a.ndim - tail:])

        return BeamSolution(self, b(system.lam, 0), b(coef), b(system.phi1), b(system.p1),
                            b(amps, 1)[..., None, :])

    def point_fields(self, omega: np.ndarray, x_over_l: np.ndarray, amplitudes: np.ndarray) -> np.ndarray:
        """z, z′, z″, z‴ (SI) elementwise: one position per frequency (and per batch entry).

        ``omega`` and ``x_over_l`` broadcast to a common shape ``sh``; ``amplitudes`` is (6,) or
        sh + (6,). Returns an array of shape (4,) + sh. Used for resonance peaks and refinement.
        """
        return self.pointwise(omega, amplitudes, np.shape(x_over_l)).eval(x_over_l)

    def fields(
        self,
        omega: np.ndarray,
        x_over_l: np.ndarray,
        amplitudes: np.ndarray,
        orders: tuple[int, ...] = (0, 1, 2, 3),
    ) -> dict[int, np.ndarray]:
        """Derivatives d^j z/dx^j (SI) at positions x/L for drives ``amplitudes`` (n_out, 6).

        ``omega`` has shape ``sh`` (broadcast with the contact arrays); ``amplitudes`` is
        (n_out, 6) in :data:`CHANNELS` order. Returns {j: array of shape sh + (n_out, n_x)}.
        """
        return self.solution(omega, amplitudes).fields(x_over_l, orders)


def cubic_extrapolation(state: np.ndarray, xi: np.ndarray, order: int = 0) -> np.ndarray:
    """Cubic extrapolation across the overhang (Eq. S11) and its ξ-derivatives.

    z(x_c + ξ) ≈ z + z′ ξ + z″ ξ²/2 + z‴ ξ³/6 from ``state`` = (z, z′, z″, z‴) at x_c (leading
    axis of length 4, broadcasting against ξ); returns d^order/dξ^order of it.
    """
    return sum(state[order + k] * xi**k / math.factorial(k) for k in range(4 - order))


@dataclass(frozen=True)
class LinearSystem:
    """The row-equilibrated system of :meth:`BeamModel.assemble` (entries of shape sh).

    - ``matrix`` (sh, 4, 4) and ``rhs`` (sh, 4, 6): unknowns (a, b, z″(x_c⁺), z‴(x_c⁺)) per unit
      drive channel;
    - ``row_scale`` (sh): product of the positive row scales, det(unscaled) = det(matrix)·row_scale;
    - ``lam`` (sh): λ = (αL)⁴ of each entry;
    - ``phi1`` (sh, 4, 2) and ``p1`` (sh, 4, 6): z, z′, z″, z‴ at x_c⁻ of segment 1's basis
      (S3, S4) and of its particular solutions (base motion, load), which field evaluation reuses.
    """

    matrix: np.ndarray
    rhs: np.ndarray
    row_scale: np.ndarray
    lam: np.ndarray
    phi1: np.ndarray
    p1: np.ndarray

    def solve(self) -> np.ndarray:
        """The unknowns per unit drive channel, (sh, 4, 6)."""
        return np.linalg.solve(self.matrix, self.rhs)


class BeamSolution:
    """Fields of one solved system, evaluated by one path on a grid or at one position per entry.

    The closed-form solution of the beam equation EI z⁗ = (m/L)(ω² − i g ω) z + q (Eq. S1) on
    both segments. The segment formulas live in :meth:`_evaluate` only: segment 1 is a S₃ + b S₄
    (+ u₀ S₁ + load particular solution), the overhang the initial-value basis S₁..S₄ started
    from the state at x_c (+ its load particular solution), or the cubic extrapolation of Eq. S11
    (:func:`cubic_extrapolation`) for ``m2``. The basis is indexed by
    :func:`nullspot._series.series_rows` alone and summed by :func:`nullspot._series.series_sum`
    (its values at x_c and the free end, which the system needs, come from the same rows,
    precomputed in :class:`BeamModel`).
    """

    def __init__(self, bm: BeamModel, lam: np.ndarray, coef: np.ndarray, phi1: np.ndarray, p1: np.ndarray,
                 amps: np.ndarray) -> None:
        # amps: (…, n_out, 6) broadcasting against sh = lam.shape
        self.model, self.lam, self.amps = bm, lam, amps
        self.shape = lam.shape
        amps_t = np.swapaxes(amps, -1, -2)
        self.c = coef @ amps_t  # (sh, 4, n_out): a, b, z″(x_c⁺), z‴(x_c⁺)
        self.left = phi1 @ self.c[..., 0:2, :] + p1 @ amps_t  # (sh, 4, n_out): z..z‴ at x_c⁻
        self.e_amp, self.u0_amp = amps[..., _ES], amps[..., _U0]

    def fields(self, x_over_l: np.ndarray, orders: tuple[int, ...] = (0, 1, 2, 3)) -> dict[int, np.ndarray]:
        """{j: d^j z/dx^j (SI)} at the positions x/L shared by every entry, each sh + (n_out, n_x)."""
        return self._evaluate(np.asarray(x_over_l, float).ravel(), orders, shared=True)

    def eval(self, x_over_l: np.ndarray) -> np.ndarray:
        """(4,) + sh array of z, z′, z″, z‴ (SI) at one position x/L per entry (broadcast to sh).

        Requires a solution from :meth:`BeamModel.pointwise` (one drive per entry).
        """
        if self.c.shape[-1] != 1:
            raise ParameterError("eval needs one drive per entry: build the solution with BeamModel.pointwise")
        x = np.broadcast_to(np.asarray(x_over_l, float), self.shape)
        out = self._evaluate(x, (0, 1, 2, 3), shared=False)
        return np.stack([out[j] for j in range(4)])

    def _evaluate(self, x: np.ndarray, orders, shared: bool) -> dict[int, np.ndarray]:
        """{j: d^j z/dx^j (SI)}: ``shared`` positions x (nx,) for all entries, else one x per entry (sh)."""
        bm, lam = self.model, self.lam
        xc = bm.layout.contact
        L = bm.probe.length
        in1 = x <= xc * (1 + 1e-15)
        if shared:
            x1, x2 = x[in1], x[~in1] - xc
            need1, need2 = x1.size > 0, x2.size > 0
            c, left, e_amp, u0_amp = self.c, self.left, self.e_amp, self.u0_amp
            sh_out = self.shape + (c.shape[-1],)

            def row(a, i):  # the i-th state row of every drive
                return a[..., i, :]
        else:
            x1, x2 = np.minimum(x, xc), np.maximum(x - xc, 0.0)
            need1, need2 = True, not bool(np.all(in1))
            c, left, e_amp, u0_amp = self.c[..., 0], self.left[..., 0], self.e_amp[..., 0], self.u0_amp[..., 0]
            sh_out = self.shape

            def row(a, i):
                return a[..., i]
        has_e, has_u0 = bool(np.any(e_amp)), bool(np.any(u0_amp))
        s_max = float(np.max(np.abs(lam))) ** 0.25 if lam.size else 0.0

        def segment(xs, load, terms):
            """Σ over the segment's basis: (coefficient, 'power' | 'moment', r) at positions xs."""
            n = min(ser.n_terms(s_max * max(float(np.max(xs)), 1e-300)), bm.n_max)
            m = 4 * n + 3
            tab = {"power": ser.power_table(xs.ravel(), m).reshape((m + 1,) + xs.shape)}
            if has_e:
                tab["moment"] = ser.moment_table(load, 0.0, xs.ravel(), m).reshape((m + 1,) + xs.shape)
            terms = [(np.broadcast_to(cf, sh_out), tab[kind], r) for cf, kind, r in terms if kind in tab]
            vals = ser.series_sum(ser.lambda_powers(lam, n), terms, orders, shared_positions=shared, unit=L)
            return dict(zip(orders, vals))

        v1 = v2 = None
        if need1:  # clamped segment: a S3 + b S4 (+ u0 S1) + load particular solution
            terms = [(row(c, 0), "power", 2), (row(c, 1), "power", 3), (e_amp, "moment", 3)]
            if has_u0:
                terms.append((u0_amp, "power", 0))
            v1 = segment(x1, bm._load1, terms)
        if need2 and bm.layout.cubic:  # m2: Eq. S11 from the state at x_c⁻
            state = np.moveaxis(left, -2 if shared else -1, 0)
            if shared:
                state = state[..., None]
            v2 = {j: cubic_extrapolation(state, x2, j) / L**j for j in orders}
        elif need2:  # overhang: initial-value basis from the state at x_c + load particular solution
            terms = [(row(left, 0), "power", 0), (row(left, 1), "power", 1), (row(c, 2), "power", 2),
                     (row(c, 3), "power", 3), (e_amp, "moment", 3)]
            v2 = segment(x2, bm._load2, terms)
        if v2 is None:
            return v1
        if v1 is None:
            return v2
        if not shared:
            return {j: np.where(in1, v1[j], v2[j]) for j in orders}
        n1 = x1.size
        prefix = bool(np.all(in1[:n1]))  # sorted positions: segment 1 first
        out = {}
        for j in orders:
            out[j] = np.empty(sh_out + (x.size,), complex)
            if prefix:
                out[j][..., :n1], out[j][..., n1:] = v1[j], v2[j]
            else:
                out[j][..., in1], out[j][..., ~in1] = v1[j], v2[j]
        return out
