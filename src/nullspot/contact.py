"""Tip–sample contact: springs, dashpots and the tip-cone compliance (Eqs. S3, S12–S18).

The contact acts at the tip apex. In the lever's own frame (component 0 along the lever axis,
component 1 perpendicular to it) the apex of a rigid tip of height H moves by u = A q with
q = (z(x_c), z'(x_c)) and A = [[0, H], [1, 0]] (Eq. S12). The sample normal and tangent in that
frame are n = (−sin θ, cos θ) and t = (cos θ, sin θ) with θ = φ + ψ, and the contact stiffness is
K_c = k1c n nᵀ + k2c t tᵀ (Eq. S17) with complex impedances k1c = k1 + iωc1, k2c = k2 + iωc2
(Eq. S3). A compliant cone C_tip = diag(1/k_cone,lat, 1/k_cone,ax) in series gives
K_eff = (K_c⁻¹ + C_tip)⁻¹ and filters the drive by S = (I + K_c C_tip)⁻¹ (Eqs. S14–S16). With
C_tip = 0, Aᵀ K_c A reproduces Bradler's auxiliary functions T, X, U (Eqs. S6–S8).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .defaults import DEFAULT_CONE_STIFFNESS, DEFAULT_NORMAL_DAMPING
from .errors import ParameterError, check_range

TipModel = Literal["rigid", "cone-scalar", "cone-full"]
TIP_MODELS: tuple[str, ...] = ("rigid", "cone-scalar", "cone-full")

#: Largest contact stiffness accepted (N/m); accuracy is tested up to 1e12.
MAX_STIFFNESS = 1e15
#: Largest dashpot accepted (N·s/m).
MAX_DAMPING = 1e3

#: Valid range of each contact spring and dashpot: (name as reported, upper bound, unit); the
#: lower bound is 0. One table serves :class:`Contact` and stiffness/damping batches of the solver.
CONTACT_RANGES: dict[str, tuple[str, float, str]] = {
    "normal_stiffness": ("normal_stiffness (k1)", MAX_STIFFNESS, "N/m"),
    "lateral_stiffness": ("lateral_stiffness (k2)", MAX_STIFFNESS, "N/m"),
    "normal_damping": ("normal_damping (c1)", MAX_DAMPING, "N*s/m"),
    "lateral_damping": ("lateral_damping (c2)", MAX_DAMPING, "N*s/m"),
}


def check_contact_value(field: str, value):
    """Validate a contact spring/dashpot (a number, or an array of batch entries) against :data:`CONTACT_RANGES`.

    Returns the float (for a number) or the float array; raises :class:`ParameterError` naming
    the first entry outside [0, upper bound].
    """
    name, high, unit = CONTACT_RANGES[field]
    if np.ndim(value) == 0:
        return check_range(name, value, 0.0, high, unit=unit)
    a = np.asarray(value, float)
    bad = np.nonzero(~(np.isfinite(a) & (a >= 0.0) & (a <= high)))
    if bad[0].size:
        first = tuple(int(b[0]) for b in bad)
        check_range(name, float(a[first]), 0.0, high, unit=unit)
    return a


@dataclass(frozen=True)
class Contact:
    """Tip–sample contact mechanics.

    - ``normal_stiffness`` [k1] N/m, ``lateral_stiffness`` [k2] N/m, or ``lateral_ratio`` k2/k1
      (give at most one of the two; neither means frictionless, k2 = 0).
    - ``normal_damping`` [c1], ``lateral_damping`` [c2] dashpots, N·s/m.
    - ``sample_slope`` [ψ] rad; the contact plane is inclined by θ = φ + ψ to the lever.
    - ``tip_model``: ``rigid`` (Bradler), ``cone-scalar`` (k2 → (1/k2 + 1/k_cone)⁻¹, Eq. S18) or
      ``cone-full`` (2×2 apex balance, Eqs. S14–S17).
    - ``cone_lateral_stiffness`` [k_cone,lat] and ``cone_axial_stiffness`` [k_cone,ax] N/m;
      ``inf`` means rigid in that direction (axial is rigid by default).
    """

    normal_stiffness: float
    lateral_stiffness: float | None = None
    lateral_ratio: float | None = None
    normal_damping: float = DEFAULT_NORMAL_DAMPING
    lateral_damping: float = 0.0
    sample_slope: float = 0.0
    tip_model: TipModel = "rigid"
    cone_lateral_stiffness: float = DEFAULT_CONE_STIFFNESS
    cone_axial_stiffness: float = math.inf

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "normal_stiffness", check_contact_value("normal_stiffness", self.normal_stiffness))
        if self.lateral_stiffness is not None and self.lateral_ratio is not None:
            raise ParameterError("give lateral_stiffness (k2) or lateral_ratio (k2/k1), not both")
        if self.lateral_stiffness is not None:
            set_(self, "lateral_stiffness", check_contact_value("lateral_stiffness", self.lateral_stiffness))
        if self.lateral_ratio is not None:
            set_(self, "lateral_ratio", check_range("lateral_ratio (k2/k1)", self.lateral_ratio, 0.0, 1e3))
        set_(self, "normal_damping", check_contact_value("normal_damping", self.normal_damping))
        set_(self, "lateral_damping", check_contact_value("lateral_damping", self.lateral_damping))
        set_(self, "sample_slope",
             check_range("sample_slope (psi)", self.sample_slope, -math.pi / 2, math.pi / 2,
                         low_inclusive=False, high_inclusive=False, unit="rad"))
        if self.tip_model not in TIP_MODELS:
            raise ParameterError(f"tip_model must be one of {', '.join(TIP_MODELS)}, got {self.tip_model!r}")
        set_(self, "cone_lateral_stiffness",
             check_range("cone_lateral_stiffness (k_cone)", self.cone_lateral_stiffness, 0.0, None,
                         low_inclusive=False, unit="N/m", allow_inf=True))
        set_(self, "cone_axial_stiffness",
             check_range("cone_axial_stiffness", self.cone_axial_stiffness, 0.0, None,
                         low_inclusive=False, unit="N/m", allow_inf=True))

    @classmethod
    def isotropic(cls, stiffness: float, **kwargs: Any) -> "Contact":
        """k1 = k2 = k* (the finite-element contact of the paper)."""
        return cls(normal_stiffness=stiffness, lateral_ratio=1.0, **kwargs)

    @property
    def k2(self) -> float:
        """Resolved lateral stiffness k2 (N/m)."""
        if self.lateral_stiffness is not None:
            return self.lateral_stiffness
        if self.lateral_ratio is not None:
            return self.lateral_ratio * self.normal_stiffness
        return 0.0

    def replace(self, **changes: Any) -> "Contact":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def complex_impedance(stiffness, damping, omega):
    """Complex contact impedance k_c = k + iωc of a spring and dashpot (Eq. S3), elementwise.

    Any consistent units (N/m and N·s/m with ω in rad/s give N/m); arrays broadcast.
    """
    return stiffness + 1j * omega * damping


def series_stiffness(k2c: np.ndarray, cone_stiffness: float) -> np.ndarray:
    """Scalar series lateral stiffness k2,eff = (1/k2c + 1/k_cone)⁻¹ (Eq. S18), elementwise.

    Any consistent stiffness unit; k2c may be complex (Eq. S3). Exactly 0 where k2c = 0 and k2c
    unchanged for a rigid cone (``cone_stiffness`` = inf).
    """
    k2c = np.asarray(k2c)
    if not math.isfinite(cone_stiffness):
        return k2c
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(k2c == 0, 0.0, k2c * cone_stiffness / (k2c + cone_stiffness))


def apex_frame(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample normal n and tangent t in the lever frame (axial, transverse) for inclination θ."""
    s, c = math.sin(theta), math.cos(theta)
    return np.array([-s, c]), np.array([c, s])


def contact_operators(
    k1c: np.ndarray,
    k2c: np.ndarray,
    theta: float,
    tip_model: str,
    cone_lateral_compliance: float,
    cone_axial_compliance: float,
    cone_stiffness_scalar: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Effective apex stiffness K_eff (…,2,2), drive filter S (…,2,2), and n, t (Eqs. S14–S17).

    K_c = k1c n nᵀ + k2c t tᵀ (Eq. S17) with n, t from :func:`apex_frame`; with a compliant cone
    the apex force balance u = A q + C_tip f (Eq. S14) gives the filter S = (I + K_c C_tip)⁻¹
    (Eq. S15) and K_eff = S K_c = (K_c⁻¹ + C_tip)⁻¹ (Eq. S16); ``cone-scalar`` replaces k2c by the
    series spring of Eq. S18 and ``rigid`` returns K_c and S = I.
    ``k1c``/``k2c`` are complex impedances of any (common broadcast) shape, in any consistent
    stiffness unit; compliances are in the inverse unit. K_eff = (K_c⁻¹ + C)⁻¹ is evaluated as
    (K_c + det K_c · adj C)/(1 + tr(K_c C) + det K_c · det C), which needs no inverse of a
    possibly singular K_c and keeps full precision when K_c ≫ 1/C.
    """
    k1c, k2c = np.broadcast_arrays(np.asarray(k1c, complex), np.asarray(k2c, complex))
    n, t = apex_frame(theta)
    if tip_model == "cone-scalar":
        k2c = series_stiffness(k2c, cone_stiffness_scalar)
    nn = np.outer(n, n)
    tt = np.outer(t, t)
    kmat = k1c[..., None, None] * nn + k2c[..., None, None] * tt
    eye = np.broadcast_to(np.eye(2, dtype=complex), kmat.shape)
    if tip_model != "cone-full":
        return kmat, eye.copy(), n, t
    cl, ca = cone_lateral_compliance, cone_axial_compliance
    det_k = k1c * k2c
    k11, k12, k22 = kmat[..., 0, 0], kmat[..., 0, 1], kmat[..., 1, 1]
    den = 1.0 + k11 * cl + k22 * ca + det_k * cl * ca
    keff = np.empty_like(kmat)
    keff[..., 0, 0] = (k11 + det_k * ca) / den
    keff[..., 0, 1] = keff[..., 1, 0] = k12 / den
    keff[..., 1, 1] = (k22 + det_k * cl) / den
    s = np.empty_like(kmat)
    s[..., 0, 0] = (1.0 + k22 * ca) / den
    s[..., 0, 1] = -k12 * ca / den
    s[..., 1, 0] = -k12 * cl / den
    s[..., 1, 1] = (1.0 + k11 * cl) / den
    return keff, s, n, t
