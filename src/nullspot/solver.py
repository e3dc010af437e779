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

import itertools
import math
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _series as ser
from .contact import Contact, apex_frame, check_contact_value, complex_impedance, contact_operators, series_stiffness
from .drive import CHANNELS, electrostatic_line_load
from .errors import ParameterError
from .probe import Probe

#: The beam models: m1 end contact (Bradler), m2 cubic overhang, m3 two segments with a rigid tip,
#: m4 two segments with an elastic tip cone (Supplementary Note 1, Fig. S16).
MODELS: tuple[str, ...] = ("m1", "m2", "m3", "m4")


class FrequencyRangeError(ParameterError):
    """A requested frequency is outside the range where the closed-form solver is validated."""


#: Smallest lever–sample gap (m) for which the body-electrostatic load of Eq. S4 is evaluated.
MIN_GAP = 1e-9
N_CHANNELS = len(CHANNELS)
#: Frequencies solved at once by :meth:`BeamModel.fields` on a long frequency axis (bounds temporaries).
FREQUENCY_CHUNK = 2048
#: Up to this many shared positions fields are evaluated with the closed-form Krylov functions.
CLOSED_FORM_POSITIONS = 16
#: Up to this many shared positions (one contact, real frequencies) :meth:`BeamModel.fields` runs
#: the fused few-position kernel (:meth:`BeamModel._few_fields`).
FEW_POSITIONS = 16
#: :meth:`BeamModel.grid_fields` takes at most this many frequencies and positions.
GRID_FREQUENCIES = 4
GRID_POSITIONS = 1024
#: Frequencies per block of the few-position kernel: its reused workspace is ~0.4 kB per frequency
#: and position, so a block stays in cache and no call allocates (and page-faults) fresh temporaries.
_FEW_CHUNK = 4096
_ES = CHANNELS.index("electrostatic")
_U0 = CHANNELS.index("u0")
_FT = CHANNELS.index("f0_lateral")
#: Length of :meth:`BeamSolution.state`: (a, b, z″, z‴ at x_c⁺), (z, z′, z″, z‴ at x_c⁻), load, base motion.
N_STATE = 10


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
        """Contact position and segment layout of ``model`` (m1–m4) for ``probe``."""
        if model not in MODELS:
            raise ParameterError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
        d = probe.tip_setback / probe.length
        if model == "m1":
            return cls(1.0, 0.0, 0.0)
        if model == "m2":
            return cls(1.0 - d, 0.0, d)
        return cls(1.0 - d, d, 0.0)


_MOMENTS: "OrderedDict[tuple, np.ndarray]" = OrderedDict()
_MOMENTS_MAX = 32  # entries; one on a 601-point grid is ≲ 1 MB
_MOMENTS_LOCK = threading.Lock()


def _memoised(cache: "OrderedDict", key: tuple, build: Callable[[], Any], limit: int):
    """``cache[key]``, built by ``build()`` on a miss (outside the lock), the least recently used
    entries beyond ``limit`` dropped: the one memo of what depends on the geometry alone (tables,
    model attributes, plans), shared by every contact."""
    with _MOMENTS_LOCK:
        hit = cache.get(key)
        if hit is not None:
            cache.move_to_end(key)
            return hit
    value = build()
    with _MOMENTS_LOCK:
        cache[key] = value
        while len(cache) > limit:
            cache.popitem(last=False)
    return value


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _load_moments(bm: "BeamModel", segment: int, xs: np.ndarray, m_max: int) -> np.ndarray:
    """:func:`nullspot._series.moment_table` of the electrostatic load (Eq. S4) on segment 1 (clamped)
    or 2 (overhang) at ``xs``, memoised: it depends on the probe, the model and the overhang's
    width only, never on the contact, and every stiffness or operating-point search builds a new
    :class:`BeamModel` per contact (the tables were ~⅓ of one ``operating_points`` call)."""
    xs = np.ascontiguousarray(xs, float)
    key = (bm.probe, bm.model, bm.overhang_width_ratio, segment, xs.shape, xs.tobytes(), m_max)
    load = bm._load1 if segment == 1 else bm._load2
    return _memoised(_MOMENTS, key, lambda: _read_only(ser.moment_table(load, 0.0, xs.ravel(), m_max)), _MOMENTS_MAX)


#: What a :class:`BeamModel` takes from its probe, model and overhang width alone (layout, scales, the
#: load and its particular solutions at x_c and the free end as λ-series), per geometry (BeamModel._geometry).
_GEOMETRY: "OrderedDict[tuple, dict]" = OrderedDict()
_POWERS: "OrderedDict[tuple, np.ndarray]" = OrderedDict()


def _power_table(xs: np.ndarray, m_max: int) -> np.ndarray:
    """:func:`nullspot._series.power_table` of ``xs`` padded for :func:`nullspot._series.series_rows`,
    memoised by the positions alone: a design study's tilt or tip height changes the probe, and so
    every other table, but not the positions (x/L) of the search grid or of x_c."""
    xs = np.ascontiguousarray(xs, float)
    return _memoised(_POWERS, (xs.shape, xs.tobytes(), m_max),
                     lambda: _read_only(ser.pad_table(ser.power_table(xs, m_max))), _MOMENTS_MAX)


_TABLES: "OrderedDict[tuple, _FewTable]" = OrderedDict()
#: :class:`_ContactPlan` and :class:`_FewPlan` per geometry (and positions, orders, drives), shared by all contacts.
_PLANS: "OrderedDict[tuple, object]" = OrderedDict()
#: Entries of _TABLES and of _PLANS (whose plans hold their tables): a table on ≤ 16 positions is
#: ≲ 0.1 MB, one on a 601-point operating-point grid ~3 MB (with its wide form), so ≲ 150 MB if every
#: entry is such a grid of a different geometry, a few MB in the usual one-probe use.
_TABLES_MAX = 16


def _few_table(bm: "BeamModel", x: np.ndarray, orders: tuple[int, ...]) -> "_FewTable":
    """The :class:`_FewTable` of ``bm``'s geometry at positions ``x``, memoised across models: like
    :func:`_load_moments` it depends on the probe, the model and the overhang's width only."""
    key = (bm.probe, bm.model, bm.overhang_width_ratio, x.shape, x.tobytes(), orders)
    return _memoised(_TABLES, key, lambda: _FewTable(bm, x, orders), _TABLES_MAX)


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
        width_ratio = float(overhang_width_ratio)
        self.__dict__.update(_memoised(_GEOMETRY, (probe, model, width_ratio),
                                       lambda: self._geometry(probe, model, width_ratio), _MOMENTS_MAX))
        self.tip_model = effective_tip_model(model, contact)
        self.theta = probe.tilt + contact.sample_slope

        def arr(field, v, default):  # batch overrides pass the same validation as Contact
            return np.asarray(default if v is None else check_contact_value(field, v), float)

        self.k1 = arr("normal_stiffness", normal_stiffness, contact.normal_stiffness)
        self.k2 = arr("lateral_stiffness", lateral_stiffness, contact.k2)
        self.c1 = arr("normal_damping", normal_damping, contact.normal_damping)
        self.c2 = arr("lateral_damping", lateral_damping, contact.lateral_damping)
        ndim = (self.k1.ndim, self.k2.ndim, self.c1.ndim, self.c2.ndim)
        self._one_contact = max(ndim) == 0
        self._flat_batch = max(ndim) <= 1

    def _geometry(self, probe: Probe, model: str, width_ratio: float) -> dict:
        """The attributes that depend on the probe, the model and the overhang's width only (not the
        contact), set on ``self`` and returned, to be memoised in :data:`_GEOMETRY`: every stiffness
        or operating-point search builds a new :class:`BeamModel` per contact."""
        self.layout = Layout.for_model(model, probe)
        L = probe.length
        ei = probe.flexural_rigidity
        self.stiffness_unit = ei / L**3  # N/m
        self._per_length = (L ** np.arange(4.0))[:, None]  # L^j: d^j/dx^j (SI) → d^j/d(x/L)^j
        self._per_length.setflags(write=False)
        self.lam_scale = probe.lever_mass * L**3 / ei  # λ = lam_scale (ω² − i g ω)
        self.g = probe.air_damping
        self.h = probe.tip_height / L
        self.tip_mass_ratio = probe.tip_mass / probe.lever_mass
        self.force_unit = L**3 / ei  # metres of deflection per newton, in scaled equations
        self.overhang_width_ratio = width_ratio

        # distributed electrostatic load (Eq. S4) per unit εr·V_AC·ΔV, scaled: f̂ = q L⁴/EI (metres per V²)
        xc_load = (self.layout.contact if model != "m1" else 1.0) * L
        x_end = L if model != "m2" else xc_load
        self.min_gap = float(np.min(probe.gap(np.array([0.0, x_end]), xc_load)))
        load_scale = L**4 / ei

        def load1(x):  # segment 1, x in units of L
            return load_scale * electrostatic_line_load(probe, x * L, xc_load)

        def load2(xi):  # overhang, ξ = x − x_c in units of L
            return load_scale * electrostatic_line_load(probe, xc_load + xi * L, xc_load, width_ratio)

        def load_at(x, width):  # either segment at x (units of L), overhang width ratio ``width``
            return load_scale * electrostatic_line_load(probe, x * L, xc_load, width)

        self._load1, self._load2, self._load_at = load1, load2, load_at
        self.n_max = ser.n_terms(ser.MAX_ALPHA_L)
        # the load's particular solutions at x_c (j = 0..3) and at the free end (j = 2, 3) are
        # Σ_k λ^k B[k, col]: one small matrix product per call (None without a load)
        self._load_matrix = None
        if self.min_gap >= MIN_GAP:
            m_max = 4 * self.n_max + 3
            mom_c = ser.pad_table(_load_moments(self, 1, np.array([self.layout.contact]), m_max))
            mom_d = ser.pad_table(_load_moments(self, 2, np.array([self.layout.overhang]), m_max))
            cols = [(mom_c, j) for j in range(4)] + [(mom_d, j) for j in (2, 3)]
            mat = np.stack([ser.series_rows(tab, 3, j, self.n_max)[:, 0] for tab, j in cols], axis=1)
            mat.setflags(write=False)
            self._load_matrix = mat
        names = ("layout", "stiffness_unit", "_per_length", "lam_scale", "g", "h", "tip_mass_ratio", "force_unit",
                 "overhang_width_ratio", "min_gap", "_load1", "_load2", "_load_at", "n_max", "_load_matrix")
        return {name: self.__dict__[name] for name in names}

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

    def max_frequency(self, damped: bool = True) -> float:
        """Highest frequency (Hz) accepted, where |α|L = MAX_ALPHA_L (of :meth:`undamped` if not ``damped``)."""
        lam_max = ser.MAX_ALPHA_L**4 / self.lam_scale
        g = self.g if damped else 0.0
        # |ω² − i g ω| = lam_max  ->  ω⁴ + g² ω² − lam_max² = 0
        w2 = (-g**2 + math.sqrt(g**4 + 4 * lam_max**2)) / 2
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
    def _ends(self, lam: np.ndarray, with_load: bool = True, alpha: np.ndarray | None = None):
        """Krylov values S₁..S₄ at x_c and at the overhang's end, (4,) + sh each, and the load's
        particular solution z..z‴ at x_c (4,) + sh and z″, z‴ at the free end (2,) + sh (None
        without a load)."""
        if alpha is None:
            alpha = ser.fourth_root(lam)
        both = ser.krylov(lam[..., None], np.array([self.layout.contact, self.layout.overhang]), alpha[..., None])
        k, d = both[..., 0], both[..., 1]
        if not with_load or self._load_matrix is None:
            return k, d, None, None
        s_max = float(np.max(np.abs(alpha))) if lam.size else 0.0
        n = min(ser.n_terms(s_max * max(self.layout.contact, self.layout.overhang)), self.n_max)
        pw = ser.lambda_powers(lam, n)
        bc = self._load_matrix[:n]
        v = np.moveaxis(pw.real @ bc + 1j * (pw.imag @ bc), -1, 0)  # (6,) + sh
        return k, d, v[:4], v[4:]

    def _boundary(self, lam: np.ndarray):
        """Segment values at x_c and at the free end for all derivative orders (the 4×4 system's blocks)."""
        k, d, pl, ql = self._ends(lam)
        kd = ser.krylov_derivative
        phi1 = np.empty(lam.shape + (4, 2), complex)
        p1 = np.zeros(lam.shape + (4, N_CHANNELS), complex)
        for j in range(4):
            phi1[..., j, 0] = kd(k, lam, 2, j)
            phi1[..., j, 1] = kd(k, lam, 3, j)
            p1[..., j, _U0] = kd(k, lam, 0, j)
            if pl is not None:
                p1[..., j, _ES] = pl[j]
        g = np.empty(lam.shape + (2, 4), complex)
        p2 = np.zeros(lam.shape + (2, N_CHANNELS), complex)
        for row, j in enumerate((2, 3)):
            for i in range(4):
                g[..., row, i] = kd(d, lam, i, j)
            if ql is not None:
                p2[..., row, _ES] = ql[row]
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

    def determinant(self, omega: np.ndarray, analytic: bool = False, damped: bool = True) -> np.ndarray:
        """A determinant of the system that vanishes exactly at the eigenfrequencies.

        By default it is det(unscaled system) times a positive factor: continuous, and for real
        (undamped) problems real with a sign change at each simple eigenfrequency. With
        ``analytic=True`` the positive factor is removed so the result is analytic in complex ω
        (for complex-eigenvalue iteration). ``damped=False``: that of :meth:`undamped` (without
        building it); a boolean array (broadcasting with ``omega``) chooses per entry, so damped and
        undamped values come from one evaluation. Evaluated by :meth:`_determinant`.
        """
        return self._determinant(omega, analytic, damped)

    def _geometry_key(self) -> tuple:
        """What the frequency-independent plans depend on: probe, model, overhang width and the
        contact's tip (not its springs or dashpots, which enter per call)."""
        key = self.__dict__.get("_gkey")
        if key is None:
            c = self.contact
            key = self._gkey = (self.probe, self.model, self.overhang_width_ratio, self.tip_model,
                                c.sample_slope, c.cone_lateral_stiffness, c.cone_axial_stiffness)
        return key

    def _contact_plan(self) -> "_ContactPlan":
        """The contact rows reduced to constants (:class:`_ContactPlan`), memoised per geometry."""
        cp = self.__dict__.get("_cplan")
        if cp is None:
            cp = self._cplan = _memoised(_PLANS, self._geometry_key(), lambda: _ContactPlan(self), 2 * _TABLES_MAX)
        return cp

    def _springs(self) -> tuple[np.ndarray, np.ndarray]:
        """(k_re, k_im), each (2, 1): k1c, k2c = k_re + iω k_im of the model's one contact, in EI/L³."""
        ks = self.__dict__.get("_ks")
        if ks is None:
            su = self.stiffness_unit
            ks = self._ks = (np.array([[float(self.k1)], [float(self.k2)]]) / su,
                             np.array([[float(self.c1)], [float(self.c2)]]) / su)
        return ks

    def _determinant(self, omega: np.ndarray, analytic: bool = False, damped: bool = True) -> np.ndarray:
        """:meth:`determinant` (of :meth:`undamped` when ``damped`` is False) without assembling the 4×4 system.

        With the contact rows A₁ = [M₀, −P R] (M₀ = P R Φ″‴ + Kq Φ, Φ = z..z‴ of S₃, S₄ at x_c) and
        the free-end rows A₂ = [G₂₁ Φ, G₂₂] (z″, z‴ of S₁..S₄ at the overhang's end), det A is the
        Laplace expansion along A₁: Σ over column pairs S of ± det A₁[:, S] · det A₂[:, S̄] — products
        of entire functions, no division, so analytic in ω. Φ and G are λ-series from the model's
        table (:class:`_FewTable`), Kq from :class:`_ContactPlan`; ω may be complex. Not analytic:
        divided by the product of the 4×4 system's row maxima, as :meth:`assemble` scales it.
        """
        omega = np.asarray(omega)
        cp = self._contact_plan()
        mixed = not isinstance(damped, (bool, np.bool_))  # damped per entry
        if cp.kind == "general" or not self._flat_batch or omega.size == 0:
            if mixed:
                return np.where(damped, self._determinant(omega, analytic, True),
                                self._determinant(omega, analytic, False))
            bm = self if damped else self.undamped()
            system = bm.assemble(omega)
            d = np.linalg.det(system.matrix)
            return d * system.row_scale if analytic else d
        if self._one_contact:
            sh = omega.shape
            if mixed and np.shape(damped) != sh[len(sh) - np.ndim(damped):]:  # (a mask along ω's last axes: ω's shape)
                sh = np.broadcast_shapes(sh, np.shape(damped))
            k_re, k_im = self._springs()
        else:
            ks = [self._batch(np.asarray(a, float), omega) for a in (self.k1, self.k2, self.c1, self.c2)]
            sh = np.broadcast_shapes(omega.shape, *(k.shape for k in ks), *((np.shape(damped),) if mixed else ()))
            su = self.stiffness_unit
            k_re = np.stack([np.broadcast_to(k, sh).ravel() for k in ks[0:2]]) / su
            k_im = np.stack([np.broadcast_to(k, sh).ravel() for k in ks[2:4]]) / su
        om = (omega if omega.shape == sh else np.broadcast_to(omega, sh)).ravel()
        n = om.size
        g = self.g
        if mixed:  # the undamped entries without air damping and dashpots
            on = np.empty(sh)
            on[...] = damped
            on = on.ravel()
            lam = self.lam_scale * (om * om - 1j * g * (om * on))
            k_im = k_im * on
        else:
            if not damped:
                g, k_im = 0.0, 0.0
            lam = self.lam_scale * (om * om - 1j * g * om)
        w_max = float(np.abs(om).max())  # |λ| ≤ m L³/EI |ω| (|ω| + g): a bound on |α|L for the terms
        s_max = (self.lam_scale * w_max * (w_max + g)) ** 0.25 if math.isfinite(w_max) else ser.MAX_ALPHA_L
        if cp.det_table is None:
            cp.det_table = _few_table(self, np.zeros(0), ()).select(False, False)
        tab_c, tab_d = cp.det_table.complex_t(s_max)
        pw = ser.lambda_powers(lam, max(tab_c.shape[0], tab_d.shape[0], 2))  # (n, nt)
        w = (pw[:, :tab_c.shape[0]] @ tab_c).reshape(n, 4, 2)  # z..z‴ of S₃, S₄ at x_c
        phi = w[:, 0:2]
        m0 = cp.pr @ w[:, 2:4] + cp.kq(om, lam, k_re, k_im) @ phi
        if tab_d.shape[1]:  # Laplace expansion along the contact rows: Σ ± minor(top) · complementary minor(bottom)
            gm = (pw[:, :tab_d.shape[0]] @ tab_d).reshape(n, 2, 4)  # z″, z‴ of S₁..S₄ at the overhang's end
            top = np.empty((n, 2, 4), complex)  # [M₀, −P R]
            top[:, :, 0:2] = m0
            top[:, :, 2:4] = cp.neg_pr
            bottom = np.empty((n, 2, 4), complex)  # [G₂₁ Φ, G₂₂]
            np.matmul(gm[:, :, 0:2], phi, out=bottom[:, :, 0:2])
            bottom[:, :, 2:4] = gm[:, :, 2:4]
            det = ((_wedge(top).reshape(n, 16) @ _LEVI_CIVITA) * _wedge(bottom).reshape(n, 16)).sum(axis=1)
        else:  # m1, m2: the free-end rows are z″⁺ = z‴⁺ = 0
            top, bottom = m0, None
            det = m0[:, 0, 0] * m0[:, 1, 1] - m0[:, 0, 1] * m0[:, 1, 0]
        if not analytic:  # divided by the row maxima of the 4×4 system
            if bottom is None:
                top = np.concatenate([m0, np.broadcast_to(cp.neg_pr, (n, 2, 2))], axis=2)
            scale = np.prod(np.abs(top).max(axis=2), axis=1)
            if bottom is not None:
                scale *= np.prod(np.abs(bottom).max(axis=2), axis=1)
            det = det / scale
        return det.reshape(sh)

    # -- fields ------------------------------------------------------------------------------
    def _solve_drives(self, omega: np.ndarray, amps: np.ndarray):
        """λ, (a, b, z″(x_c⁺), z‴(x_c⁺)) and z..z‴ at x_c⁻ for drives ``amps`` (…, n_out, 6).

        The same equations as :meth:`assemble`, reduced by hand: the free-end rows give
        (z″, z‴)(x_c⁺) = H (z, z′)(x_c) + h through the overhang's 2×2 block G (S₁, S₂, λS₄ at
        its end), and the two contact rows, still in the spring frame of :meth:`contact_terms`,
        become a 2×2 system in (a, b) solved by row equilibration and partial pivoting —
        elementwise over all entries, for the given drives only. Where G is near-singular (the
        overhang, clamped at x_c, resonates: |det G| < 1e-6 of its terms) the full 4×4 system of
        :meth:`assemble` is solved instead. Returns lam (sh), c and left, each sh + (4, n_out).
        """
        lam = self.lam(omega)
        p_mat, kq, dq = self.contact_terms(omega)
        sh = np.broadcast_shapes(lam.shape, kq.shape[:-2], amps.shape[:-2])
        lam = np.broadcast_to(lam, sh)
        amps_in = amps
        amps = np.broadcast_to(amps, sh + amps.shape[-2:])
        n_out = amps.shape[-1 - 1]
        e, u = amps[..., _ES], amps[..., _U0]  # sh + (n_out,)
        has_e, has_u = self._load_matrix is not None and bool(np.any(e)), bool(np.any(u))
        alpha = ser.fourth_root(lam)
        kv, dv, pl, ql = self._ends(lam, has_e, alpha)
        lm = lam[..., None]
        k1, k2, k3, k4 = (v[..., None] for v in kv)
        lk4 = lm * k4
        zero = np.zeros(sh + (n_out,), complex)
        p0, p1, p2, p3 = zero, zero, zero, zero  # particular state at x_c⁻ (base motion, load)
        if has_u:
            p0, p1, p2, p3 = u * k1, u * lk4, u * (lm * k3), u * (lm * k2)
        if has_e:
            p0, p1, p2, p3 = (pj + e * v[..., None] for pj, v in zip((p0, p1, p2, p3), pl))
        if self.layout.overhang > 0:
            d1, d2, d3, d4 = (v[..., None] for v in dv)
            ld2, ld3, ld4 = lm * d2, lm * d3, lm * d4
            det_g = d1 * d1 - ld2 * d4
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = -1.0 / det_g
            h00, h01 = (d1 * ld3 - d2 * ld2) * inv, (d1 * ld4 - d2 * ld3) * inv
            h10, h11 = (d1 * ld2 - ld4 * ld3) * inv, (d1 * ld3 - ld4 * ld4) * inv
            if has_e:
                q2, q3 = e * ql[0][..., None], e * ql[1][..., None]
                h0, h1 = (d1 * q2 - d2 * q3) * inv, (d1 * q3 - ld4 * q2) * inv
            else:
                h0 = h1 = zero
            bad = ~(np.abs(det_g) >= 1e-6 * (np.abs(d1) ** 2 + np.abs(ld2 * d4)))[..., 0]
        else:  # m1, m2: zero-length overhang, (z″, z‴)(x_c⁺) = 0
            h00 = h01 = h10 = h11 = h0 = h1 = 0.0
            bad = None
        # J = (−z‴ + z‴(x_c⁺), z″ − z″(x_c⁺)) as rows on (a, b) plus the particular part
        j0a, j0b = -lk4 + h10 * k3 + h11 * k2, -k1 + h10 * k4 + h11 * k3
        j1a, j1b = k1 - h00 * k3 - h01 * k2, k2 - h00 * k4 - h01 * k3
        j0p = -p3 + h10 * p0 + h11 * p1 + h1
        j1p = p2 - h00 * p0 - h01 * p1 - h0
        pm = np.asarray(p_mat).reshape(-1, 2, 2)[0]
        kq = np.broadcast_to(kq, sh + (2, 2))
        if amps_in.ndim == 2:  # the same drives for every entry: one matrix product
            drive = np.broadcast_to((dq.reshape(-1, N_CHANNELS) @ amps_in.T).reshape(dq.shape[:-1] + (n_out,)),
                                    sh + (2, n_out))
        else:
            drive = np.broadcast_to(dq, sh + (2, N_CHANNELS)) @ np.swapaxes(amps, -1, -2)  # sh + (2, n_out)
        rows = []
        for r in range(2):
            kr0, kr1 = kq[..., r, 0, None], kq[..., r, 1, None]
            rows.append((pm[r, 0] * j0a + pm[r, 1] * j1a + kr0 * k3 + kr1 * k2,
                         pm[r, 0] * j0b + pm[r, 1] * j1b + kr0 * k4 + kr1 * k3,
                         drive[..., r, :] - kr0 * p0 - kr1 * p1 - pm[r, 0] * j0p - pm[r, 1] * j1p))
        (m00, m01, r0), (m10, m11, r1) = rows
        s0 = np.maximum(np.abs(m00), np.abs(m01))
        s1 = np.maximum(np.abs(m10), np.abs(m11))
        with np.errstate(divide="ignore", invalid="ignore"):
            m00, m01, r0 = m00 / s0, m01 / s0, r0 / s0
            m10, m11, r1 = m10 / s1, m11 / s1, r1 / s1
            swap = np.abs(m10) > np.abs(m00)
            m00, m10 = np.where(swap, m10, m00), np.where(swap, m00, m10)
            m01, m11 = np.where(swap, m11, m01), np.where(swap, m01, m11)
            r0, r1 = np.where(swap, r1, r0), np.where(swap, r0, r1)
            f = m10 / m00
            b = (r1 - f * r0) / (m11 - f * m01)
            a = (r0 - m01 * b) / m00
            # (exactly at an undamped eigenfrequency the system is singular and the state infinite)
            z = k3 * a + k4 * b + p0
            dz = k2 * a + k3 * b + p1
            c = np.stack([a, b, h00 * z + h01 * dz + h0, h10 * z + h11 * dz + h1], axis=-2)
            left = np.stack([z, dz, k1 * a + k2 * b + p2, lk4 * a + k1 * b + p3], axis=-2)
        if bad is not None and np.any(bad):
            system = self.assemble(omega)
            coef = np.broadcast_to(system.solve(), sh + (4, N_CHANNELS))[bad]
            amps_t = np.swapaxes(amps[bad], -1, -2)
            c[bad] = coef @ amps_t
            left[bad] = (np.broadcast_to(system.phi1, sh + (4, 2))[bad] @ c[bad][..., 0:2, :]
                         + np.broadcast_to(system.p1, sh + (4, N_CHANNELS))[bad] @ amps_t)
        return lam, alpha, c, left

    def solution(self, omega: np.ndarray, amplitudes: np.ndarray) -> "BeamSolution":
        """Solve once at ``omega`` for drives ``amplitudes`` (n_out, 6) and return the fields' evaluator.

        The result's :meth:`BeamSolution.fields` evaluates every entry on one grid of positions.
        """
        omega = np.asarray(omega)
        amps = np.atleast_2d(np.asarray(amplitudes, float))
        self._require_load(amps)
        lam, alpha, c, left = self._solve_drives(omega, amps)
        return BeamSolution(self, lam, c, left, amps, alpha)

    def pointwise(self, omega: np.ndarray, amplitudes: np.ndarray, x_shape: tuple = ()) -> "BeamSolution":
        """Solve once at ``omega`` for positions that may change (one per entry): see :meth:`BeamSolution.eval`.

        ``amplitudes`` is (6,) or broadcasts to sh + (6,), where sh is the common shape of the
        solved entries and ``x_shape``.
        """
        omega = np.asarray(omega)
        amps = np.asarray(amplitudes, float)
        self._require_load(amps)
        lam, alpha, c, left = self._solve_drives(omega, amps[..., None, :])
        sh = np.broadcast_shapes(lam.shape, tuple(x_shape))

        def b(a, tail=2):
            return np.broadcast_to(a, sh + a.shape[a.ndim - tail:])

        return BeamSolution(self, b(lam, 0), b(c), b(left), b(amps, 1)[..., None, :], b(alpha, 0))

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
        A long 1-D frequency axis (one contact) is solved in chunks of :data:`FREQUENCY_CHUNK`
        written into the result, so temporaries stay the size of one chunk.
        """
        omega = np.asarray(omega)
        if (omega.dtype.kind in "fiu" and omega.size and np.ndim(amplitudes) == 2
                and 0 < np.size(x_over_l) <= FEW_POSITIONS
                and (omega.ndim == 1 if self._one_contact else self._flat_batch)):
            return self._few_fields(omega, x_over_l, amplitudes, orders)
        one_contact = self._one_contact
        if omega.ndim != 1 or omega.size <= FREQUENCY_CHUNK or not one_contact:
            return self.solution(omega, amplitudes).fields(x_over_l, orders)
        out: dict[int, np.ndarray] = {}
        for i in range(0, omega.size, FREQUENCY_CHUNK):
            part = self.solution(omega[i:i + FREQUENCY_CHUNK], amplitudes).fields(x_over_l, orders)
            for j, v in part.items():
                if j not in out:
                    out[j] = np.empty((omega.size,) + v.shape[1:], complex)
                out[j][i:i + v.shape[0]] = v
        return out

    def grid_fields(self, omega: np.ndarray, x_over_l: np.ndarray, amplitudes: np.ndarray,
                    orders: tuple[int, ...] = (0, 1, 2, 3), stacked: bool = False) -> dict[int, np.ndarray]:
        """:meth:`fields` of one contact at ≤ :data:`GRID_FREQUENCIES` frequencies on a grid of positions
        that recurs (e.g. the operating-point search grid), through the fused kernel.

        Same result layout as :meth:`fields` (``stacked``: one array (len(orders), …) instead of the
        dict). The grid's table is built once per geometry and positions (a few map evaluations'
        worth) and shared by every contact, so a repeated grid costs a fraction of the map path; a
        one-off map should use :meth:`fields`.
        """
        omega = np.asarray(omega, float)
        x = np.asarray(x_over_l, float).ravel()
        if not (self._one_contact and omega.ndim == 1 and 0 < omega.size <= GRID_FREQUENCIES
                and 0 < x.size <= GRID_POSITIONS):
            raise ParameterError(f"grid_fields takes one contact, 1..{GRID_FREQUENCIES} frequencies and 1.."
                                 f"{GRID_POSITIONS} positions, got {omega.shape} and {x.size}")
        return self._few_fields(omega, x, np.atleast_2d(np.asarray(amplitudes, float)), tuple(orders), stacked)

    def state_basis(self, omega: np.ndarray, x_over_l: np.ndarray, orders: tuple[int, ...] = (0,)) -> dict[int, np.ndarray]:
        """Fields per unit entry of a solution's :meth:`BeamSolution.state`: {j: sh + (N_STATE, n_x)}.

        The fields are linear in the state (a, b, z″(x_c⁺), z‴(x_c⁺); z…z‴ at x_c⁻; the load and
        base-motion amplitudes), with a basis that depends on the probe, λ(ω) and x only — not on
        the contact. So ``fields(ω, x, amps)[j] == Σ_s solution(ω, amps).state()[…, s] ·
        state_basis(ω, x)[j][…, s, :]``: a fit that changes only the contact re-solves the small
        system and reuses the basis. Evaluated by the one evaluator, :class:`BeamSolution`.
        """
        omega = np.asarray(omega)
        lam = self.lam(omega)
        eye = np.eye(N_STATE)
        c = np.broadcast_to(eye[0:4], lam.shape + (4, N_STATE))
        left = np.broadcast_to(eye[4:8], lam.shape + (4, N_STATE))
        amps = np.zeros((N_STATE, N_CHANNELS))
        if self._load_matrix is not None:  # no load basis where the load is not evaluated (gap too small)
            amps[8, _ES] = 1.0
        amps[9, _U0] = 1.0
        return BeamSolution(self, lam, c, left, amps).fields(x_over_l, orders)

    def local_fields(self, omega: np.ndarray, load: np.ndarray, x0: np.ndarray, state0: np.ndarray,
                     x: np.ndarray) -> np.ndarray:
        """z, z′, z″, z‴ (SI), (4, m), at positions x/L from the exact z..z‴ (SI) ``state0`` (4, m) at
        nearby positions ``x0`` on the same segment: the initial-value solution of Eq. S1 across h = x − x0.

        One entry per (ω, x0, x), arrays (m,); ``load`` (m,) is the electrostatic amplitude
        (channel ``electrostatic``) of each entry's drive (the only drive acting inside a segment).
        z^(d)(x0 + h) = Σ_i z^(i)(x0) S_(i+1)^(d)(h) + load · ∫₀ʰ S_(4−d)(h − t) q(x0 + t) dt, with
        S₁..S₄ as λ-series in λh⁴ (three terms: |λ h⁴| ≤ 1e-5 for |h| ≤ 2e-3 even at |α|L = 20, the
        first dropped term ~1e-5³/12! ≈ 2e-24) and the load's integral by a 6-point Gauss–Legendre
        rule (its integrand is smooth across |h| wherever the gap d(x) ≫ |h| L sin φ, as the load's moment tables
        assume over the whole segment). ``m2``'s overhang is the cubic of Eq. S11: λ = 0 and no load there. Meant for |h| up to a few grid steps (~1e-2); the error
        grows like (|α| h)¹²/12! beyond. Used to refine minima next to grid samples.
        """
        omega, load, x0, x = (np.asarray(a, float) for a in (omega, load, x0, x))
        xc = self.layout.contact
        lam = self.lam(omega)
        seg2 = x0 > xc * (1 + 1e-15)
        if self.layout.cubic:
            lam = np.where(seg2, 0.0, lam)
            load = np.where(seg2, 0.0, load)
        h = x - x0
        scale = self._per_length  # z^(i) (SI) · L^i = d^i z/d(x/L)^i
        s = np.asarray(state0) * scale
        # S₁..S₄ at h and at h − t = h (1 − u) for the Gauss nodes u: (4, m, 1 + G)
        v = h[:, None] * _LOCAL_V
        mu = lam[:, None] * (v * v) ** 2
        inv = _LOCAL_INV[:, :, None, None]
        vp = np.empty((4,) + v.shape)  # v^k, k = 0..3
        vp[0] = 1.0
        vp[1] = v
        np.multiply(v, v, out=vp[2])
        np.multiply(vp[2], v, out=vp[3])
        basis = (inv[:, 0] + mu * (inv[:, 1] + mu * inv[:, 2])) * vp
        sv = basis[:, :, 0]
        ext = np.concatenate([lam * sv, sv])  # ext[4 + i − d] = d^d/dh^d S_(i+1)
        out = (s[None, :, :] * ext[_LOCAL_IDX]).sum(axis=1)
        if self._load_matrix is not None and load.any():
            width = self.overhang_width_ratio
            q = self._load_at(x0[:, None] + h[:, None] * _LOCAL_GL_U,
                              width if width == 1.0 else np.where(seg2, width, 1.0)[:, None])
            part = (basis[:, :, 1:] * (q * _LOCAL_GL_W)).sum(axis=-1) * h  # ∫₀ʰ S_k(h − t) q dt, k = 1..4
            out += load * part[::-1]  # the d-th derivative takes S_(4−d)
        return out / scale

    # -- fused few-position kernel -------------------------------------------------------------
    def _few_plan(self, x_over_l, orders, amplitudes) -> "_FewPlan":
        """Everything of :meth:`_few_fields` that does not depend on the frequencies or the springs (memoised per geometry)."""
        x = np.asarray(x_over_l, float).ravel()
        amps = np.asarray(amplitudes, float)
        key = (self._geometry_key(), x.tobytes(), tuple(orders), amps.tobytes(), amps.shape)

        def build():  # (a plan exists only for drives the geometry's gap admits)
            self._require_load(amps)
            return _FewPlan(self, _few_table(self, x, tuple(orders)), x, amps)

        return _memoised(_PLANS, key, build, 2 * _TABLES_MAX)

    def _general_fields(self, omega: np.ndarray, amps: np.ndarray, x: np.ndarray, orders, stacked: bool):
        """:meth:`BeamSolution.fields` of one solve, as a dict or stacked (the fallback of :meth:`_few_fields`)."""
        f = self.solution(omega, amps).fields(x, orders)
        return np.stack([f[j] for j in orders]) if stacked else f

    def _few_fields(self, omega: np.ndarray, x_over_l, amplitudes, orders, stacked: bool = False):
        """:meth:`fields` for one contact at a few shared positions: one fused pass over the frequencies.

        The same equations as :meth:`_solve_drives` and :meth:`BeamSolution.fields`: every basis
        value the solve and the evaluation need (S₁..S₄ and their derivatives at x_c, at the
        overhang's end and at the positions, and the particular solutions of the drives used) is
        a λ-series Σ_k λ^k T[c, k] with a frequency-independent table T (:class:`_FewTable`), so
        all of them come from two real matrix products with the powers λ^k (one for the clamped
        segment, one with fewer terms for the short overhang); the overhang block G and the two
        contact rows (:class:`_FewPlan`) are then eliminated on whole (2, 2, n) stacks and the
        2×2 system in (a, b) is solved by row equilibration and partial pivoting, all
        frequency-last. Where the overhang's block may be singular (|α|·overhang ≥ 1) and is,
        the general path is used. ``stacked``: one array (len(orders), …) instead of the dict.
        """
        plan = self._few_plan(x_over_l, orders, amplitudes)
        omega = np.asarray(omega, float)
        w_max = float(omega.max())
        if not (math.isfinite(w_max) and float(omega.min()) > 0.0):  # NaN, inf, ω ≤ 0: the general path
            return self._general_fields(omega, plan.amps, plan.x, orders, stacked)
        ls, g = self.lam_scale, self.g
        s_max = (ls * w_max * math.sqrt(w_max * w_max + g * g)) ** 0.25  # |α|L at the highest frequency
        if s_max * self.layout.overhang >= 1.0 and self._overhang_singular(omega):
            return self._general_fields(omega, plan.amps, plan.x, orders, stacked)
        tab = plan.table
        if not tab.contiguous or (not self._one_contact and plan.kind == "general"):
            return self._general_fields(omega, plan.amps, plan.x, orders, stacked)
        sh = omega.shape
        k_re = k_im = None
        if self._one_contact:
            contacts = self._springs()
        else:  # a batch of contacts: one entry per (contact, frequency), flattened
            ks = [self._batch(np.asarray(a, float), omega) for a in (self.k1, self.k2, self.c1, self.c2)]
            sh = np.broadcast_shapes(sh, *(k.shape for k in ks))
            flat = [np.broadcast_to(k, sh).ravel() for k in ks]
            k_re = np.stack(flat[0:2]) / self.stiffness_unit  # k1c, k2c = k_re + iω k_im (Eq. S3)
            k_im = np.stack(flat[2:4]) / self.stiffness_unit
            omega = np.broadcast_to(omega, sh).ravel()
        n = omega.size
        chunk = _FEW_CHUNK
        wide = tab.wide_only
        if wide:  # the kernel needs only the rows at x_c and the overhang's end (views, no copies)
            nt, nt_d = tab.terms(s_max)
            table_c, table_d = tab.table_c[:tab.solve_c, :nt], tab.table_d[:tab.solve_d, :nt_d]
        else:
            table_c, table_d = tab.truncated(s_max)
        res = np.empty((len(tab.orders), n, plan.n_out, tab.n1 + tab.n2), complex)
        out = res.transpose(0, 2, 3, 1)  # (nj, n_out, nx, n) view the kernel writes into
        ws = plan.workspace(min(n, chunk))
        for i in range(0, n, chunk):
            m = min(chunk, n - i)
            if m != ws.n:
                ws = plan.workspace(m, keep=False)
            ki = contacts if k_re is None else (k_re[:, i:i + m], k_im[:, i:i + m])
            self._few_kernel(omega[i:i + m], plan, ws, table_c, table_d, out[..., i:i + m], ki, wide)
        res = res.reshape((len(tab.orders),) + sh + res.shape[2:])
        return res if stacked else dict(zip(tab.orders, res))

    def _overhang_singular(self, omega: np.ndarray) -> bool:
        """True where the overhang's free-end block G₂₂ is near-singular at some of ``omega`` (see :meth:`_solve_drives`)."""
        lam = self.lam(omega)
        _, d, _, _ = self._ends(lam, with_load=False)
        d1, d2, d4 = d[0], d[1], lam * d[3]
        det = d1 * d1 - d2 * d4
        return not bool(np.all(np.abs(det) >= 1e-6 * (np.abs(d1) ** 2 + np.abs(d2 * d4))))

    def _few_kernel(self, omega, plan: "_FewPlan", ws: "_FewWorkspace", table_c, table_d, out,
                    contacts=None, wide: bool = False) -> None:
        """One block of :meth:`_few_fields`: all temporaries live in the reused workspace ``ws``.

        ``contacts`` = (k_re, k_im): k1c, k2c = k_re + iω k_im, each (2, n) for a batch of contacts or
        (2, 1) for the model's one contact. ``wide`` (many positions, few frequencies): the fields at the positions come from one real
        matrix product of the positions' table (rows (order, position), columns (basis, λ^k)) with
        the coefficients × λ^k, instead of basis values per frequency (:meth:`_FewTable.wide`).
        """
        mul, sub = np.multiply, np.subtract
        n = omega.size
        nt_c, nt_d = table_c.shape[1], table_d.shape[1]
        nt = max(nt_c, nt_d, 2)
        pw = ws.pw[:nt]  # λ^k
        lam = pw[1]
        ls = self.lam_scale
        mul(omega, omega, out=lam.real)
        lam.real *= ls
        mul(omega, -ls * self.g, out=lam.imag)
        small = n <= _FEW_SMALL
        have = 2  # λ^k for k < have; doubling: λ^(have+i) = λ^(1+i) λ^(have−1)
        while have < nt:
            m = min(have - 1, nt - have)
            mul(pw[1:1 + m], pw[have - 1], out=pw[have:have + m])
            have += m
        wf = ws.pw_f[:nt]
        tab, get, y = plan.table, plan.table.get, ws.y
        if wide:  # the values at x_c (and the overhang's end) only: table_c holds just those rows
            np.matmul(table_c, wf[:nt_c], out=ws.y_f[:tab.solve_c])
        else:
            np.matmul(table_c, wf[:nt_c], out=ws.y_f)  # every basis value of the clamped segment
        w = get(y, "w", n)  # (z..z‴ at x_c, [S₃, S₄], n)
        has_u, has_e = plan.has_u, plan.has_e
        pvec = None  # particular state at x_c⁻ (base motion, load), (4, n_out, n), next to w in ws.wx
        if has_u or has_e:
            pvec = ws.wx[:, 2:]
            if has_u:
                mul(get(y, "wu", n)[:, None, :], plan.u_col, out=pvec)
            if has_e:
                if has_u:
                    pvec += get(y, "we", n)[:, None, :] * plan.e_col
                else:
                    mul(get(y, "we", n)[:, None, :], plan.e_col, out=pvec)
        kq, drive = plan.contact(omega, lam, ws, contacts, self)
        pr = plan.pr_c
        qmat, t22 = ws.qmat, ws.t22
        hn = hmat = yd = None
        if nt_d:
            if wide:
                np.matmul(table_d, wf[:nt_d], out=ws.yd_f[:tab.solve_d])
            else:
                np.matmul(table_d, wf[:nt_d], out=ws.yd_f)
            yd = ws.yd
            gm = get(yd, "g", n)  # z″, z‴ of S₁..S₄ at the overhang's end, (2, 4, n)
            g00, g01, g10, g11 = gm[0, 2], gm[0, 3], gm[1, 2], gm[1, 3]
            inv, gi = ws.v1, ws.gi
            mul(g00, g11, out=inv)
            inv -= mul(g01, g10, out=ws.v2)
            np.reciprocal(inv, out=inv)
            hmat = ws.hmat  # G₂₂⁻¹ G₂₁: (z″, z‴)⁺ = −hmat q − hn
            if small:  # G₂₂⁻¹ = adj G₂₂ / det
                mul(gm[_ADJ_ROWS, _ADJ_COLS], _ADJ_SIGN * inv, out=gi)
            else:
                mul(g11, inv, out=gi[0, 0])
                mul(g00, inv, out=gi[1, 1])
                np.negative(inv, out=inv)
                mul(g01, inv, out=gi[0, 1])
                mul(g10, inv, out=gi[1, 0])
            _contract(gi, gm[:, 0:2], hmat, t22, small)
            if has_e:
                hn = ws.hn
                _contract(gi, mul(get(yd, "ge", n)[:, None, :], plan.e_col, out=ws.t2n_b), hn, ws.t2n, small)
            q2 = qmat[:, 0:2]
            _contract(pr[:, :, None], hmat, q2, t22, small)
            q2 += kq
        else:
            qmat[:, 0:2] = kq
        # contact rows P R (y⁻ − y⁺) + Kq q = D: [Kq + P R hmat, P R] (z, z′, z″, z‴)⁻ = D − P R hn,
        # y⁻ = w (a, b) + pvec: one product of qmat with [w, pvec + (0, hn)]
        tn = ws.t2n
        if pvec is None:
            mat, rhs = ws.mat, drive
            _contract(qmat, w, mat, t22, small)
        else:
            wx, mx = ws.wx, ws.mx
            wx[:, 0:2] = w
            if hn is not None:  # (rows 2, 3 of wx[:, 2:] are not used below: the overhang starts from z, z′)
                pvec[2:4] += hn
            _contract(qmat, wx, mx, ws.t2x, small)
            mat, rhs = mx[:, 0:2], sub(drive, mx[:, 2:], out=ws.rhs)
        with np.errstate(divide="ignore", invalid="ignore"):  # scaled partial pivoting
            mag, scale = ws.mag, ws.scale
            np.abs(mat, out=mag)
            np.maximum(mag[:, 0], mag[:, 1], out=scale)  # row scales: the pivot is the larger |m_r0|/s_r
            swap = mul(mag[1, 0], scale[0], out=ws.r1) > mul(mag[0, 0], scale[1], out=ws.r2)
            if swap.any():
                mat[...] = np.where(swap, mat[::-1], mat)
                rhs[...] = np.where(swap, rhs[::-1], rhs)
            f = np.divide(mat[1, 0], mat[0, 0], out=ws.v1)
            ab = ws.ab  # (a, b), (2, n_out, n)
            den = sub(mat[1, 1], mul(f, mat[0, 1], out=ws.v2), out=ws.v2)
            sub(rhs[1], mul(f, rhs[0], out=ab[1]), out=ab[1])
            ab[1] /= den
            sub(rhs[0], mul(mat[0, 1], ab[1], out=ab[0]), out=ab[0])
            ab[0] /= mat[0, 0]
        # exactly at an undamped eigenfrequency the system is singular and the state infinite
        if wide:
            w1, w2 = tab.wide()
        if tab.n1 and wide:
            cb = [ab[0], ab[1]] + ([plan.u_col] if has_u else []) + ([plan.e_col] if has_e else [])
            _wide_product(w1, cb, pw[:nt_c], out[:, :, tab.s1])
        elif tab.n1:
            e1 = get(y, "e1", n)  # (nj, 2, n1, n)
            o1 = out[:, :, tab.s1]
            t1 = ws.t_e1
            mul(e1[:, 0, None], ab[0, None, :, None], out=o1)
            o1 += mul(e1[:, 1, None], ab[1, None, :, None], out=t1)
            if has_u:
                o1 += mul(get(y, "e1u", n)[:, None], plan.u_eval, out=t1)
            if has_e:
                o1 += mul(get(y, "e1e", n)[:, None], plan.e_eval, out=t1)
        if tab.n2:
            rows = 4 if tab.cubic is not None else 2  # z..z‴ (m2) or z, z′ at x_c⁻, (rows, n_out, n)
            state = _contract(w[:rows], ab, ws.state[:rows], ws.t4n[:rows], small)
            if pvec is not None:
                state += pvec[:rows]
            o2 = out[:, :, tab.s2]
            if tab.cubic is not None:  # m2: Eq. S11 from the state at x_c⁻
                o2[...] = (tab.cubic[:, :, None, :, None] * state[None, :, :, None, :]).sum(1)
            else:  # overhang: initial-value basis from (z, z′, z″⁺, z‴⁺) + the load's particular part
                coef = ws.coef
                coef[0:2] = state[0:2]
                _contract(hmat, state[0:2], coef[2:4], tn, small)
                if hn is not None:
                    coef[2:4] += hn
                np.negative(coef[2:4], out=coef[2:4])
                if wide:
                    _wide_product(w2, list(coef) + ([plan.e_col] if has_e else []), pw[:nt_d], o2)
                    return
                e2 = get(yd, "e2", n)
                t2 = ws.t_e2
                mul(e2[:, 0, None], coef[0, None, :, None], out=o2)
                for k in range(1, 4):
                    o2 += mul(e2[:, k, None], coef[k, None, :, None], out=t2)
                if has_e:
                    o2 += mul(get(yd, "e2e", n)[:, None], plan.e_eval, out=t2)


def _wide_product(table: np.ndarray, coefs: list, pw: np.ndarray, out: np.ndarray) -> None:
    """out (nj, n_out, nx, n) = Σ_(k,b) table[(j, x), (k, b)] · λ^k coefs[b]: the fields of one segment
    from its :meth:`_FewTable.wide` table, coefficients ``coefs`` (each broadcasting to (n_out, n))
    and λ-powers ``pw`` (nt, n), as one real matrix product."""
    nj, n_out, nx, n = out.shape
    cb = np.empty((len(coefs), n_out, n), complex)
    for b, c in enumerate(coefs):
        cb[b] = c
    cmat = (pw[:, None, None, :] * cb[None]).reshape(-1, n_out * n)  # (nt·basis, n_out·n)
    res = (table[:, :cmat.shape[0]] @ cmat.view(float)).view(complex)  # (nj·nx, n_out·n)
    out[...] = res.reshape(nj, nx, n_out, n).transpose(0, 2, 1, 3)


#: :meth:`BeamModel.local_fields`: 1/(4n+k)! (k = 0..3 for S₁..S₄, n = 0..2), the index of
#: d^d S_(i+1)/dh^d in [λ S, S] and the 6-point Gauss–Legendre rule on [0, 1].
_LOCAL_INV = np.array([[1.0 / math.factorial(4 * n + k) for n in range(3)] for k in range(4)])
_LOCAL_IDX = 4 + np.arange(4)[None, :] - np.arange(4)[:, None]  # (d, i)
_GL6 = np.polynomial.legendre.leggauss(6)
_LOCAL_GL_U, _LOCAL_GL_W = (1.0 + _GL6[0]) / 2.0, _GL6[1] / 2.0
_LOCAL_V = np.concatenate([[1.0], 1.0 - _LOCAL_GL_U])  # h and h − t over h
#: Signs of the adjugate of a stack of 2×2 matrices laid out (2, 2, n), and where its entries sit
#: in the overhang's (2, 4, n) block G (G₂₂ = columns 2, 3).
_ADJ_SIGN = np.array([[1.0, -1.0], [-1.0, 1.0]])[:, :, None]
_ADJ_ROWS, _ADJ_COLS = np.array([[1, 0], [1, 0]]), np.array([[3, 3], [2, 2]])


def _levi_civita4() -> np.ndarray:
    """ε_ijkl / 4: Σ ε/4 W(top)_ij W(bottom)_kl is the Laplace expansion of a 4×4 determinant along its
    first two rows (each 2×2 minor appears in W twice, each pair of them four times)."""
    eps = np.zeros((4, 4, 4, 4))
    for perm in itertools.permutations(range(4)):
        inv = sum(1 for a in range(4) for b in range(a + 1, 4) if perm[a] > perm[b])
        eps[perm] = (-1.0) ** inv / 4.0
    return eps


_LEVI_CIVITA = _levi_civita4().reshape(16, 16) + 0j  # (ij, kl), complex for one BLAS product


def _wedge(rows: np.ndarray) -> np.ndarray:
    """The 2×2 minors of a stack of 2×4 blocks (n, 2, 4) as antisymmetric (n, 4, 4): W_ij = a_i b_j − a_j b_i."""
    outer = rows[:, 0, :, None] * rows[:, 1, None, :]
    return outer - outer.transpose(0, 2, 1)


#: From this many positions the kernel evaluates the fields as one matrix product with the positions'
#: table (``wide``): only :meth:`BeamModel.grid_fields` reaches it, at ≤ GRID_FREQUENCIES frequencies
#: (``fields`` takes ≤ FEW_POSITIONS positions here), so there are always more positions than frequencies.
_FEW_WIDE = 32
#: The blocks of :class:`_FewTable` at the evaluation positions (the rest are at x_c and the overhang's end).
_POSITION_BLOCKS = frozenset(("e1", "e1u", "e1e", "e2", "e2e"))
#: Up to this many frequencies per block the kernel prefers fewer, larger numpy operations.
_FEW_SMALL = 256
#: Workspaces of the few-position kernel kept for reuse (process-wide, least recently used dropped).
_FEW_POOL = 4
_WORKSPACES: dict = {}


def _contract(a: np.ndarray, b: np.ndarray, out: np.ndarray, tmp: np.ndarray, small: bool) -> np.ndarray:
    """out[r, c] = Σ_k a[r, k] b[k, c] over stacks laid out frequency-last (a (R, K, n|1), b (K, C, n)).

    Few frequencies: one product and one sum; many: K products accumulated in place (no temporary
    larger than ``out``; ``tmp`` has its shape).
    """
    if small:
        return np.sum(a[:, :, None] * b[None], axis=1, out=out)
    np.multiply(a[:, 0, None], b[0], out=out)
    for k in range(1, a.shape[1]):
        out += np.multiply(a[:, k, None], b[k], out=tmp)
    return out
#: R in J = (−Δz‴, Δz″) = R Δ(z″, z‴) (the contact's moment and shear jumps, Eq. S10).
_JUMP = np.array([[0.0, -1.0], [1.0, 0.0]])


class _FewTable:
    """Series coefficients of every basis value :meth:`BeamModel._few_fields` needs (per geometry and positions).

    Named blocks of rows, each row the coefficients T[k] of one value Σ_k λ^k T[k] (built by
    :func:`nullspot._series.series_rows` from power and moment tables, the basis's one index):

    - clamped segment (``table_c``): ``w`` z..z‴ of S₃, S₄ at x_c (4, 2); ``wu``/``we`` z..z‴ of
      S₁ (base motion) and of the load's particular solution P₁ at x_c (4,); ``e1`` d^j/dx^j (SI)
      of S₃, S₄ at the segment-1 positions (nj, 2, n1), ``e1u``/``e1e`` of S₁ and P₁ (nj, n1);
    - overhang (``table_d``, ξ ≤ overhang, fewer terms): ``g`` z″, z‴ of S₁..S₄ at its end (2, 4),
      ``ge`` of its particular solution P₂ (2,); ``e2`` d^j/dx^j (SI) of S₁..S₄ at the overhang
      positions (nj, 4, n2), ``e2e`` of P₂ (nj, n2).

    :meth:`select` keeps the blocks of the drives in use (base motion, load).
    """

    def __init__(self, bm: BeamModel, x: np.ndarray, orders: tuple[int, ...]) -> None:
        lay, L = bm.layout, bm.probe.length
        nmax = bm.n_max
        m_max = 4 * nmax + 3
        has_load = bm._load_matrix is not None
        in1 = x <= lay.contact * (1 + 1e-15)
        self.i1, self.i2 = np.nonzero(in1)[0], np.nonzero(~in1)[0]
        x1, x2 = x[self.i1], x[self.i2] - lay.contact
        self.n1, self.n2, self.orders = x1.size, x2.size, orders
        contiguous = [idx.size == 0 or idx[-1] - idx[0] + 1 == idx.size for idx in (self.i1, self.i2)]
        self.contiguous = all(contiguous)  # each segment's positions one run (else: the general path)
        self.s1, self.s2 = (slice(int(idx[0]), int(idx[-1]) + 1) if idx.size else slice(0, 0)
                            for idx in (self.i1, self.i2))
        self.x_max, self.x_d = lay.contact, lay.overhang

        padded: dict = {}  # one power (and moment) table per set of positions (x_c, overhang end, x1, x2)
        jo = np.array(orders)[:, None]  # the orders (leading axis) against the bases

        def power(xs, r, j):  # rows of the bases r for the derivatives j (broadcast, shape B): B + (nmax, nx)
            tab = padded.get(id(xs))
            if tab is None:
                tab = padded[id(xs)] = _power_table(xs, m_max)
            return ser.series_rows(tab, r, j, nmax)

        def moment(load, xs, j):  # the load's particular solution (r = 3): j.shape + (nmax, nx)
            if not has_load:
                return np.zeros(np.shape(j) + (nmax, xs.size))
            segment = 1 if load is bm._load1 else 2
            tab = padded.get((segment, id(xs)))
            if tab is None:
                tab = padded[(segment, id(xs))] = ser.pad_table(_load_moments(bm, segment, xs, m_max))
            return ser.series_rows(tab, 3, j, nmax)

        def at(rows):  # (nj, …, nmax, nx) rows of the orders → (nj, …, nx, nmax), derivatives in SI
            return np.swapaxes(rows, -1, -2) / (float(L) ** jo).reshape((-1,) + (1,) * (rows.ndim - 1))

        xc, xd = np.array([lay.contact]), np.array([lay.overhang])
        j4, j23 = np.arange(4), np.array([2, 3])
        c_blocks = {"w": power(xc, np.array([[2, 3]]), j4[:, None])[..., 0],  # (4, 2, nmax)
                    "wu": power(xc, 0, j4)[..., 0], "we": moment(bm._load1, xc, j4)[..., 0]}
        d_blocks = {}
        if lay.overhang > 0:
            d_blocks["g"] = power(xd, np.arange(4)[None, :], j23[:, None])[..., 0]  # (2, 4, nmax)
            d_blocks["ge"] = moment(bm._load2, xd, j23)[..., 0]
        if x1.size:  # (…, n1, nmax) blocks, derivatives in SI
            c_blocks["e1"] = at(power(x1, np.array([[2, 3]]), jo))
            c_blocks["e1u"] = at(power(x1, 0, jo[:, 0]))
            c_blocks["e1e"] = at(moment(bm._load1, x1, jo[:, 0]))
        self.cubic = None
        if x2.size and lay.cubic:  # m2: d^j/dξ^j of Σ_k state_k ξ^k/k!, per order (nj, 4, n2)
            self.cubic = np.zeros((len(orders), 4, x2.size))
            for jj, j in enumerate(orders):
                for k in range(j, 4):
                    self.cubic[jj, k] = x2 ** (k - j) / math.factorial(k - j) / L**j
        elif x2.size:
            d_blocks["e2"] = at(power(x2, np.arange(4)[None, :], jo))
            d_blocks["e2e"] = at(moment(bm._load2, x2, jo[:, 0]))
        self._all = (c_blocks, d_blocks)
        self._selected: dict = {}
        self.nmax = nmax
        # many positions (a search grid): only ever evaluated in the kernel's wide mode, whose position
        # blocks are :meth:`wide`'s layout, not rows of table_c/table_d (so they are not copied there)
        self.wide_only = x.size >= _FEW_WIDE

    def select(self, has_u: bool, has_e: bool) -> "_FewTable":
        """The table restricted to the blocks used with (and without) base motion and load (cached)."""
        key = (has_u, has_e)
        hit = self._selected.get(key)
        if hit is not None:
            return hit
        skip = {"wu", "e1u"} if not has_u else set()
        if not has_e:
            skip |= {"we", "e1e", "ge", "e2e"}
        out = object.__new__(_FewTable)
        out.__dict__.update({k: v for k, v in self.__dict__.items() if k not in ("_all", "_selected", "_truncated", "_complex_t", "_complex_last", "_wide")})
        out.blocks, out._positions = {}, {}
        tables = []
        for src in self._all:
            rows, start = [], 0
            for name, arr in src.items():
                if name in skip:
                    continue
                if self.wide_only and name in _POSITION_BLOCKS:
                    out._positions[name] = arr
                    continue
                flat = arr.reshape(-1, self.nmax)
                out.blocks[name] = (start, start + flat.shape[0], arr.shape[:-1])
                rows.append(flat)
                start += flat.shape[0]
            tables.append(np.ascontiguousarray(np.concatenate(rows)) if rows else np.zeros((0, self.nmax)))
        out.table_c, out.table_d = tables
        # the rows of the values at x_c and at the overhang's end come first in each table
        out.solve_c = sum(v[1] - v[0] for k, v in out.blocks.items() if k in ("w", "wu", "we"))
        out.solve_d = sum(v[1] - v[0] for k, v in out.blocks.items() if k in ("g", "ge"))
        self._selected[key] = out
        return out

    def wide(self) -> tuple[np.ndarray, np.ndarray]:
        """The position blocks rearranged for :func:`_wide_product` (built once): rows (order, position),
        columns (k, basis) with the bases S₃, S₄ (, S₁, P₁) of the clamped segment and S₁..S₄ (, P₂) of
        the overhang, so that the first nt·(bases) columns are the table truncated to nt terms."""
        hit = self.__dict__.get("_wide")
        if hit is not None:
            return hit
        if not self.wide_only:
            raise ValueError(f"a table on {self.n1 + self.n2} positions has no wide form (≥ {_FEW_WIDE})")
        nj = len(self.orders)

        def part(names, nx):
            blocks = [self._positions[name].reshape((nj, -1, nx, self.nmax)) for name in names
                      if name in self._positions]  # (nj, basis, nx, k)
            if not blocks:
                return np.zeros((0, 0))
            return np.ascontiguousarray(np.concatenate(blocks, axis=1).transpose(0, 2, 3, 1).reshape(nj * nx, -1))

        hit = self._wide = (part(("e1", "e1u", "e1e"), self.n1), part(("e2", "e2e"), self.n2))
        return hit

    def terms(self, s_max: float) -> tuple[int, int]:
        """λ-series terms of the clamped segment's and the overhang's tables for |α|L ≤ ``s_max``."""
        nt = min(ser.n_terms(s_max * self.x_max), self.nmax)
        return nt, (min(ser.n_terms(s_max * self.x_d), nt) if self.table_d.shape[0] else 0)

    def truncated(self, s_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Contiguous (table_c, table_d) truncated to the terms needed for |α|L ≤ ``s_max`` (cached)."""
        nt, nt_d = self.terms(s_max)
        cache = self.__dict__.setdefault("_truncated", {})
        hit = cache.get((nt, nt_d))
        if hit is None:
            hit = cache[(nt, nt_d)] = (np.ascontiguousarray(self.table_c[:, :nt]),
                                       np.ascontiguousarray(self.table_d[:, :nt_d]))
        return hit

    def complex_t(self, s_max: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`truncated` transposed to (terms, rows) and complex, for λ-powers laid out (n, terms) (cached)."""
        last = self.__dict__.get("_complex_last")
        if last is not None and last[0] == s_max:
            return last[1]
        c, d = self.truncated(s_max)
        cache = self.__dict__.setdefault("_complex_t", {})
        key = (c.shape[1], d.shape[1])
        hit = cache.get(key)
        if hit is None:
            hit = cache[key] = (np.ascontiguousarray(c.T) + 0j, np.ascontiguousarray(d.T) + 0j)
        self._complex_last = (s_max, hit)
        return hit

    def get(self, y: np.ndarray, name: str, n: int) -> np.ndarray:
        """Block ``name`` of the values ``y`` (rows of one table), shaped (block shape…, n)."""
        start, stop, shape = self.blocks[name]
        return y[start:stop].reshape(shape + (n,))



class _ContactPlan:
    """The contact rows of :meth:`BeamModel.contact_terms` reduced to constants (one per model).

    For one contact the impedances are k + iωc (Eq. S3), so a rigid tip's rows are linear in
    (k1c, k2c), a cone-scalar tip's in (k1c, k2c_eff) (Eq. S18) and a cone-full tip's (Eq. S16)
    are N(β)/den(β) with numerators and denominator linear in β = (1, k1c, k2c, k1c k2c). The
    frames are those of :meth:`BeamModel.contact_terms` (spring frame for rigid and cone-scalar
    tips, lever frame for cone-full); a tip height ≈ 0 (``kind`` ``general``) uses
    :meth:`BeamModel.contact_terms` itself. It depends on the probe, model and tip only (the springs
    and dashpots enter per call), so it is shared by every contact stiffness.
    """

    def __init__(self, bm: BeamModel) -> None:
        c, h, su = bm.contact, bm.h, bm.stiffness_unit
        tip = bm.tip_model
        if tip == "cone-full" and math.isinf(c.cone_lateral_stiffness) and math.isinf(c.cone_axial_stiffness):
            tip = "rigid"
        n, t = apex_frame(bm.theta)
        self.n, self.t = n, t
        self.det_table = None  # the values at x_c and the overhang's end (BeamModel._determinant)
        p_mat = None
        if h < 1e-6:
            self.kind = "general"
        elif tip != "cone-full":  # spring frame: rows k1c (Aᵀn)ᵀ, k2c (Aᵀt)ᵀ
            p_mat = np.stack([n, t]) @ np.array([[0.0, 1.0 / h], [1.0, 0.0]])
            self.ck = np.array([[n[1], h * n[0]], [t[1], h * t[0]]])
            self.kind = "rigid" if tip == "rigid" else "cone-scalar"
            if tip != "rigid":
                self.cone = c.cone_lateral_stiffness / su
        else:  # cone-full, lever frame: K_eff = (K_c + det K_c adj C)/den, S likewise (Eq. S16)
            self.kind = "cone-full"
            cl, ca = su / c.cone_lateral_stiffness, su / c.cone_axial_stiffness
            one, k1, k2, dk = np.eye(4)
            nn, tt = np.outer(n, n), np.outer(t, t)
            kc = nn[:, :, None] * k1 + tt[:, :, None] * k2  # K_c on β, (2, 2, 4)
            self.den = (one + cl * kc[0, 0] + ca * kc[1, 1] + cl * ca * dk)[None, :]
            self.keff = kc + np.array([[ca, 0.0], [0.0, cl]])[:, :, None] * dk
            self.s_op = np.array([[one + ca * kc[1, 1], -ca * kc[0, 1]], [-cl * kc[1, 0], one + cl * kc[0, 0]]])
            p_mat = np.array([[0.0, 1.0 / h], [1.0, 0.0]])
            self.ck = np.stack([self.keff[:, 1], h * self.keff[:, 0]], axis=1).reshape(4, 4)  # Kq·den on β
        if p_mat is None:
            p_mat = np.asarray(bm.contact_terms(np.array([1.0]))[0]).reshape(-1, 2, 2)[0]
        self.p_mat, self.pr = p_mat, p_mat @ _JUMP  # P and P R (R of _JUMP)
        self.pr_c, self.neg_pr = self.pr + 0j, -self.pr
        self.mass = None
        if bm.tip_mass_ratio:  # Kq += P diag(−m_T/m λ, −(H/4)² m_T/m λ) (Eqs. S6, S8)
            mvec = np.array([-bm.tip_mass_ratio, -(h / 4.0) ** 2 * bm.tip_mass_ratio])
            self.mass = (p_mat * mvec)[:, :, None] + 0j

    def kq(self, omega: np.ndarray, lam: np.ndarray, k_re: np.ndarray, k_im: np.ndarray) -> np.ndarray:
        """Kq (N, 2, 2) at ``omega`` (N,), real or complex, with λ = ``lam`` and k1c, k2c = k_re + iω k_im ((2, 1|N))."""
        kk = (k_re + 1j * omega * k_im).T  # (N, 2)
        if self.kind == "cone-full":
            beta = np.empty((omega.size, 4), complex)
            beta[:, 0] = 1.0
            beta[:, 1:3] = kk
            np.multiply(kk[:, 0], kk[:, 1], out=beta[:, 3])
            kq = ((beta @ self.ck.T) / (beta @ self.den.T)).reshape(-1, 2, 2)
        else:
            if self.kind == "cone-scalar":  # k2 in series with the cone (Eq. S18)
                kk = np.stack([kk[:, 0], series_stiffness(kk[:, 1], self.cone)], axis=1)
            kq = kk[:, :, None] * self.ck
        if self.mass is not None:
            kq = kq + self.mass[:, :, 0] * lam[:, None, None]
        return kq


class _FewPlan:
    """The frequency-independent part of one :meth:`BeamModel._few_fields` call (positions, orders, drives).

    Holds the table blocks of the drives in use, the drive amplitudes shaped for the kernel,
    and the contact rows of the model's :class:`_ContactPlan` with the drives' columns
    (D·amplitudes) reduced to constants the same way.
    """

    def __init__(self, bm: BeamModel, table: _FewTable, x: np.ndarray, amps: np.ndarray) -> None:
        self.x, self.amps, self.n_max = x, amps, bm.n_max
        self.n_out = amps.shape[0]
        u, e = amps[:, _U0], amps[:, _ES]
        self.has_u, self.has_e = bool(u.any()), bm._load_matrix is not None and bool(e.any())
        self.table = table.select(self.has_u, self.has_e)
        self.u_col, self.e_col = u[:, None] + 0j, e[:, None] + 0j
        self.u_eval, self.e_eval = u[None, :, None, None] + 0j, e[None, :, None, None] + 0j
        cp = bm._contact_plan()
        self.kind, self.mass = cp.kind, cp.mass
        self.p_mat, self.pr, self.pr_c = cp.p_mat, cp.pr, cp.pr_c
        ad, af = amps[:, (0, 1)].T, amps[:, (2, _FT)].T * bm.force_unit  # (2, n_out): sample and tip-force drives
        if cp.kind == "rigid":
            ck = cp.ck
            self.ck_rigid, self.ad_rigid, self.af_rigid = ck, ad, af
        elif cp.kind == "cone-scalar":
            self.cone = cp.cone
            self.ck, self.ad, self.af = cp.ck[:, :, None], ad[:, :, None], af[:, :, None]
        elif cp.kind == "cone-full":
            n, t, keff, s_op = cp.n, cp.t, cp.keff, cp.s_op
            self.den, self.ck = cp.den, cp.ck
            dq = (np.einsum("rib,i,o->rob", keff, n, ad[0]) + np.einsum("rib,i,o->rob", keff, t, ad[1])
                  + np.einsum("rib,i,o->rob", s_op, n, af[0]) + np.einsum("rib,i,o->rob", s_op, t, af[1]))
            self.nd = dq.reshape(-1, 4)  # Dq·amplitudes·den on β, (2·n_out, 4)

    def workspace(self, n: int, keep: bool = True) -> "_FewWorkspace":
        """The temporaries of :meth:`BeamModel._few_kernel` for blocks of ``n`` frequencies.

        Reused per thread from a small process-wide pool keyed by the arrays' shapes (at most
        :data:`_FEW_POOL` workspaces are kept, ≲ 7 MB each), so repeated calls allocate nothing large.
        """
        tab = self.table
        key = (threading.get_ident(), n, tab.table_c.shape[0], tab.table_d.shape[0], self.n_out,
               len(tab.orders), tab.n1, tab.n2, self.n_max)
        ws = _WORKSPACES.pop(key, None)
        if ws is None:
            ws = _FewWorkspace(self, n)
        if keep:
            _WORKSPACES[key] = ws  # most recently used last
            while len(_WORKSPACES) > _FEW_POOL:
                _WORKSPACES.pop(next(iter(_WORKSPACES)))
        ws.qmat[:, 2:4] = self.pr_c[:, :, None]
        return ws

    def contact(self, omega: np.ndarray, lam: np.ndarray, ws: "_FewWorkspace",
                contacts, bm: BeamModel) -> tuple[np.ndarray, np.ndarray]:
        """Kq (2, 2, n) and Dq·amplitudes (2, n_out, n) at the frequencies ``omega`` (λ = ``lam``).

        ``contacts`` = (k_re, k_im), each (2, n) (one contact per entry) or (2, 1) (one contact for
        all): k1c, k2c = k_re + iω k_im; ``bm`` the model (for a tip height ≈ 0, kind ``general``).
        """
        n = omega.size
        kind = self.kind
        k_re, k_im = contacts
        if kind == "rigid":
            kq, drive, ck, ad = ws.kq, ws.drive, self.ck_rigid, self.ad_rigid
            np.multiply(ck[:, :, None], k_re[:, None, :], out=kq.real)
            np.multiply(ad[:, :, None], k_re[:, None, :], out=drive.real)
            drive.real += self.af_rigid[:, :, None]
            if k_im.shape[1] == 1:  # one contact: constant · ω
                np.multiply(ck[:, :, None] * k_im[:, None, :], omega, out=kq.imag)
                np.multiply(ad[:, :, None] * k_im[:, None, :], omega, out=drive.imag)
            else:
                np.multiply(ck[:, :, None], k_im[:, None, :], out=kq.imag)
                kq.imag *= omega
                np.multiply(ad[:, :, None], k_im[:, None, :], out=drive.imag)
                drive.imag *= omega
        elif kind == "general":
            _, kq, dq = bm.contact_terms(omega)
            kq, drive = kq.transpose(1, 2, 0), (dq @ self.amps.T).transpose(1, 2, 0)
        else:
            kk = np.empty((2, n), complex)
            kk.real[...] = k_re
            np.multiply(k_im, omega, out=kk.imag)
            if kind == "cone-scalar":  # k2 in series with the cone (Eq. S18)
                kk[1] = series_stiffness(kk[1], self.cone)
                kq = kk[:, None, :] * self.ck
                drive = kk[:, None, :] * self.ad
                drive += self.af
            else:  # cone-full: real matrices on the interleaved (re, im) view of β
                beta = np.empty((4, n), complex)
                beta[0] = 1.0
                beta[1:3] = kk
                np.multiply(kk[0], kk[1], out=beta[3])
                beta_f = beta.view(float)
                inv = (self.den @ beta_f).view(complex)
                np.reciprocal(inv, out=inv)
                kq, drive = ws.kq, ws.drive
                np.matmul(self.ck, beta_f, out=kq.view(float).reshape(4, 2 * n))
                np.matmul(self.nd, beta_f, out=drive.view(float).reshape(-1, 2 * n))
                kq *= inv
                drive *= inv
        if self.mass is not None:
            kq += np.multiply(self.mass, lam, out=ws.t22)
        return kq, drive


class _FewWorkspace:
    """Preallocated temporaries of one :class:`_FewPlan` for blocks of ``n`` frequencies (complex unless noted)."""

    def __init__(self, plan: _FewPlan, n: int) -> None:
        tab, no = plan.table, plan.n_out
        nj = len(tab.orders)
        self.n = n
        self.pw = np.empty((plan.n_max, n), complex)
        self.pw[0] = 1.0
        self.pw_f = self.pw.view(float)
        self.y_f = np.empty((tab.table_c.shape[0], 2 * n))
        self.yd_f = np.empty((tab.table_d.shape[0], 2 * n))
        self.y, self.yd = self.y_f.view(complex), self.yd_f.view(complex)
        c = complex
        self.kq, self.gi, self.hmat, self.t22, self.mat = (np.empty((2, 2, n), c) for _ in range(5))
        self.drive, self.hn, self.t2n, self.t2n_b, self.rhs, self.ab = (np.empty((2, no, n), c) for _ in range(6))
        self.state, self.t4n, self.coef = (np.empty((4, no, n), c) for _ in range(3))
        self.wx = np.empty((4, 2 + no, n), c)  # [w, particular state] at x_c⁻
        self.mx, self.t2x = np.empty((2, 2 + no, n), c), np.empty((2, 2 + no, n), c)
        self.qmat = np.empty((2, 4, n), c)
        self.v1, self.v2 = np.empty(n, c), np.empty(n, c)
        self.mag, self.scale = np.empty((2, 2, n)), np.empty((2, n))
        self.r1, self.r2 = np.empty(n), np.empty(n)
        self.t_e1 = np.empty((nj, no, tab.n1, n), c)
        self.t_e2 = np.empty((nj, no, tab.n2, n), c)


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

    def __init__(self, bm: BeamModel, lam: np.ndarray, c: np.ndarray, left: np.ndarray, amps: np.ndarray,
                 alpha: np.ndarray | None = None) -> None:
        # c: (sh, 4, n_out) a, b, z″(x_c⁺), z‴(x_c⁺); left: (sh, 4, n_out) z..z‴ at x_c⁻;
        # amps: (…, n_out, 6) broadcasting against sh = lam.shape
        self.model, self.lam, self.amps = bm, lam, amps
        self.shape = lam.shape
        self.c, self.left = c, left
        self.alpha = ser.fourth_root(lam) if alpha is None else alpha  # αL
        self.e_amp, self.u0_amp = amps[..., _ES], amps[..., _U0]

    def state(self) -> np.ndarray:
        """sh + (n_out, N_STATE): per drive (a, b, z″(x_c⁺), z‴(x_c⁺), z, z′, z″, z‴ at x_c⁻, load, base
        motion) — the coefficients of :meth:`BeamModel.state_basis`."""
        lead = self.c.shape[:-2] + self.c.shape[-1:]
        return np.concatenate([np.swapaxes(self.c, -1, -2), np.swapaxes(self.left, -1, -2),
                               np.broadcast_to(self.e_amp, lead)[..., None],
                               np.broadcast_to(self.u0_amp, lead)[..., None]], axis=-1)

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
        s_max = float(np.max(np.abs(self.alpha))) if lam.size else 0.0

        # a few shared positions or one per entry: closed-form Krylov functions (cost independent
        # of frequency); field maps on many positions: the series as two real matrix products
        closed = (not shared) or x.size <= CLOSED_FORM_POSITIONS

        def segment(xs, load, terms):
            """Σ over the segment's basis: (coefficient, 'power' | 'moment', r) at positions xs."""
            out = None
            if closed:
                lam_x, alpha_x = (lam[..., None], self.alpha[..., None]) if shared else (lam, self.alpha)
                kv = ser.krylov(lam_x, xs, alpha_x)
                out = {}
                for j in orders:
                    acc = 0.0
                    for cf, kind, r in terms:
                        if kind == "power":
                            d = ser.krylov_derivative(kv, lam_x, r, j)
                            acc = acc + (cf[..., :, None] * d[..., None, :] if shared else cf * d)
                    out[j] = acc / L**j if j else acc
                terms = [t for t in terms if t[1] == "moment"]
            if not has_e:
                terms = [t for t in terms if t[1] != "moment"]
            if not terms:
                return out
            n = min(ser.n_terms(s_max * max(float(np.max(xs)), 1e-300)), bm.n_max)
            m = 4 * n + 3
            tab = {"power": ser.power_table(xs.ravel(), m).reshape((m + 1,) + xs.shape)} if not closed else {}
            if has_e:
                tab["moment"] = _load_moments(bm, 1 if load is bm._load1 else 2, xs.ravel(), m).reshape((m + 1,) + xs.shape)
            terms = [(np.broadcast_to(cf, sh_out), tab[kind], r) for cf, kind, r in terms if kind in tab]
            vals = ser.series_sum(ser.lambda_powers(lam, n), terms, orders, shared_positions=shared, unit=L)
            if out is None:
                return dict(zip(orders, vals))
            return {j: out[j] + v for j, v in zip(orders, vals)}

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
