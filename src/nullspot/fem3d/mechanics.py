"""Frequency-domain linear elasticity of the probe, contact springs at the apex, modal analysis.

Weak form on the probe (µm, µN, kg, s; stress in MPa):

    K u + iω C u + (−ω² + iω g) M u = f(ω)

K: isotropic linear elasticity (E, ν) plus the contact springs, M: mass (density ρ), g: the beam
model's mass-proportional air damping (Eq. S1: μ(ω² − i g ω) z), C: the contact dashpots. The base
face ``clamp`` is fixed (u = 0); in the half model u_y = 0 on the mirror plane. The tip–sample
contact is three springs/dashpots along the sample axes (t = lever-plane tangent of the sample,
y, n = sample normal), K_c = kx t tᵀ + ky ŷŷᵀ + kz n nᵀ, spread uniformly over the flat apex patch
(per area K_c / A). The piezo drive is a sample displacement d along n: the springs' far ends move,
giving the apex load (K_c + iω C_c) d n.

Frequency responses are computed on a Ritz basis — the first undamped contact modes (shift-invert
Lanczos, :func:`scipy.sparse.linalg.eigsh` with an NGSolve sparse Cholesky factor) plus the static
responses K⁻¹ f of every load (the "mode-acceleration" correction) — on which the damped system,
non-proportional contact dashpots included, is solved exactly at any frequency. Below the highest
retained mode this reproduces the full forced response to the accuracy of the eigenvectors (checked
in the tests against a direct complex solve).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..probe import Probe
from ..errors import ParameterError
from .errors import FEMSolveError, require_ngsolve
from .geometry import SI_DENSITY, SI_POISSON, SI_YOUNG, Mesh3D

#: Vertical contact damping of Table S1 (20 µN·s/m), N·s/m.
DEFAULT_NORMAL_DAMPING = 20e-6


@dataclass(frozen=True)
class Material:
    """Isotropic elastic solid. ``density=None`` means: chosen so the lever mass equals the beam's."""

    young: float = SI_YOUNG
    poisson: float = SI_POISSON
    density: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.young) and self.young > 0):
            raise ParameterError(f"Young's modulus must be positive, got {self.young!r} Pa")
        if not -1.0 < self.poisson < 0.5:
            raise ParameterError(f"Poisson ratio must lie in (−1, 0.5), got {self.poisson!r}")
        if self.density is not None and not (math.isfinite(self.density) and self.density > 0):
            raise ParameterError(f"density must be positive, got {self.density!r} kg/m³")

    def resolved_density(self, probe: Probe, lever_volume_m3: float) -> tuple[float, str]:
        """(ρ in kg/m³, how it was chosen)."""
        if self.density is not None:
            return self.density, "given"
        return probe.lever_mass / lever_volume_m3, "beam lever mass / lever volume (shares the beam's mass)"


@dataclass(frozen=True)
class ContactSprings:
    """Springs and dashpots at the apex along the sample axes (t, y, n), N/m and N·s/m."""

    kx: float
    ky: float
    kz: float
    cx: float = 0.0
    cy: float = 0.0
    cz: float = DEFAULT_NORMAL_DAMPING

    def __post_init__(self) -> None:
        for f in ("kx", "ky", "kz", "cx", "cy", "cz"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"contact {f} must be finite and ≥ 0, got {v!r}")

    @classmethod
    def isotropic(cls, k_star: float, normal_damping: float = DEFAULT_NORMAL_DAMPING,
                  lateral_damping: float = 0.0) -> "ContactSprings":
        """kx = ky = kz = k* (the paper's COMSOL contact), dashpots as in Table S1."""
        return cls(k_star, k_star, k_star, lateral_damping, lateral_damping, normal_damping)


def _frame(tilt: float):
    s, c = math.sin(tilt), math.cos(tilt)
    t = np.array([c, 0.0, s])
    n = np.array([-s, 0.0, c])
    y = np.array([0.0, 1.0, 0.0])
    return t, y, n


def contact_matrix(tilt: float, a: float, b: float, c: float) -> np.ndarray:
    """a t tᵀ + b ŷŷᵀ + c n nᵀ in the lever frame."""
    t, y, n = _frame(tilt)
    return a * np.outer(t, t) + b * np.outer(y, y) + c * np.outer(n, n)


@dataclass
class MechanicalSystem:
    """Assembled K, M, C and loads of one probe and contact on a mesh."""

    m3d: Mesh3D
    probe: Probe
    material: Material
    springs: ContactSprings
    order: int
    fes: Any
    K: Any
    M: Any
    C: Any
    density: float
    density_source: str
    free: np.ndarray
    freedofs: Any = None
    loads: dict = field(default_factory=dict)  # name -> (numpy vector on free dofs, frequency power)
    seconds: float = 0.0

    @property
    def n_dofs(self) -> int:
        return int(self.free.size)

    def _np(self, vec) -> np.ndarray:
        return np.array(vec.FV().NumPy()[self.free])


def assemble(m3d: Mesh3D, probe: Probe, springs: ContactSprings, material: Material = Material(),
             order: int = 3, tip_material: Material | None = None) -> MechanicalSystem:
    """Assemble the elastic, mass and dashpot matrices and the piezo loads (µm units).

    ``tip_material`` (default: ``material``) acts below the lever's underside (z < 0), i.e. on the
    tip; its ``density=None`` means the lever's resolved density.
    """
    ngs = require_ngsolve()
    from ngsolve import BND, BilinearForm, CoefficientFunction, Id, LinearForm, Sym, Trace, VectorH1, ds, dx, grad

    t0 = time.perf_counter()
    g = m3d.geometry
    mesh = m3d.mesh
    # the space lives on the whole mesh (so that the electrostatic load, a volume integral over the
    # air, is assembled in the same numbering); only the probe's DOFs are free
    kw = dict(order=int(order), dirichlet="clamp")
    if g.symmetric:
        kw["dirichlety"] = "sym"
    fes = VectorH1(mesh, **kw)
    freedofs = fes.FreeDofs() & fes.GetDofs(mesh.Materials("probe"))
    u, v = fes.TnT()
    rho_si, src = material.resolved_density(probe, g.lever_volume())
    tip = material if tip_material is None else tip_material
    rho_tip = rho_si if tip.density is None else tip.density

    def lame(mat: Material):
        E, nu = mat.young * 1e-6, mat.poisson  # MPa = µN/µm²
        return E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))

    (mu_l, lam_l), (mu_t, lam_t) = lame(material), lame(tip)
    from ngsolve import IfPos, z as zc

    mu, lam = IfPos(zc, mu_l, mu_t), IfPos(zc, lam_l, lam_t)  # the tip is the probe below z = 0
    rho = IfPos(zc, rho_si, rho_tip) * 1e-18  # kg/µm³

    def sigma(e):
        return 2 * mu * e + lam * Trace(e) * Id(3)

    eps_u, eps_v = Sym(grad(u)), Sym(grad(v))
    area_full = m3d.apex_area_um2 * m3d.mirror_factor
    Kc = contact_matrix(g.tilt, springs.kx, springs.ky, springs.kz) / area_full  # µN/µm per µm²
    Cc = contact_matrix(g.tilt, springs.cx, springs.cy, springs.cz) / area_full  # µN·s/µm per µm²
    Kcf = CoefficientFunction(tuple(Kc.ravel()), dims=(3, 3))
    Ccf = CoefficientFunction(tuple(Cc.ravel()), dims=(3, 3))
    apex = mesh.Boundaries("apex")
    with ngs.TaskManager():
        K = BilinearForm(fes, symmetric=True)
        K += InnerProduct_(sigma(eps_u), eps_v) * dx("probe")
        K += (Kcf * u) * v * ds(definedon=apex)
        K.Assemble()
        M = BilinearForm(fes, symmetric=True)
        M += rho * u * v * dx("probe")
        M.Assemble()
        C = BilinearForm(fes, symmetric=True)
        C += (Ccf * u) * v * ds(definedon=apex)
        C.Assemble()
        n = _frame(g.tilt)[2]
        fk = LinearForm(fes)
        fk += (Kcf * CoefficientFunction(tuple(n))) * v * ds(definedon=apex)
        fk.Assemble()
        fc = LinearForm(fes)
        fc += (Ccf * CoefficientFunction(tuple(n))) * v * ds(definedon=apex)
        fc.Assemble()
    free = np.nonzero(np.array(list(freedofs), bool))[0]
    sys_ = MechanicalSystem(m3d=m3d, probe=probe, material=material, springs=springs, order=int(order), fes=fes,
                            K=K, M=M, C=C, density=rho_si, density_source=src, free=free, freedofs=freedofs)
    # piezo drive per µm of sample displacement along n: (K_c + iω C_c) d n
    sys_.loads["piezo_k"] = sys_._np(fk.vec)
    sys_.loads["piezo_c"] = sys_._np(fc.vec)
    sys_.seconds = time.perf_counter() - t0
    return sys_


def InnerProduct_(a, b):
    from ngsolve import InnerProduct

    return InnerProduct(a, b)


def _scipy_matrix(ngmat, free: np.ndarray):
    import scipy.sparse as sp

    rows, cols, vals = ngmat.COO()
    n = ngmat.height
    A = sp.csr_matrix((np.asarray(vals), (np.asarray(rows), np.asarray(cols))), shape=(n, n))
    return A[free][:, free].tocsr()


def _sym_full(A):
    """The full matrix (NGSolve may export a symmetric matrix as its lower triangle only)."""
    import scipy.sparse as sp

    if sp.triu(A, 1).nnz:
        return A
    return (A + A.T - sp.diags(A.diagonal())).tocsr()


@dataclass
class RitzBasis:
    """Modes + static load responses, M-orthonormal, with the reduced matrices."""

    V: np.ndarray  # (n_free, m)
    eigenfrequencies_hz: np.ndarray  # undamped modes of K, M (contact springs included)
    n_modes: int
    Kr: np.ndarray
    Mr: np.ndarray
    Cr: np.ndarray
    loads: dict  # name -> reduced vector (m,)
    seconds: float


def ritz_basis(system: MechanicalSystem, n_modes: int = 6, extra_loads: dict | None = None) -> RitzBasis:
    """First ``n_modes`` undamped modes and static responses of every load → reduced model."""
    ngs = require_ngsolve()
    import scipy.sparse.linalg as spla

    t0 = time.perf_counter()
    loads = dict(system.loads)
    if extra_loads:
        loads.update(extra_loads)
    Ksp = _sym_full(_scipy_matrix(system.K.mat, system.free))
    Msp = _sym_full(_scipy_matrix(system.M.mat, system.free))
    Csp = _sym_full(_scipy_matrix(system.C.mat, system.free))
    # factor K once (clamped, so positive definite) with NGSolve's sparse Cholesky
    with ngs.TaskManager():
        inv = system.K.mat.Inverse(system.freedofs, inverse="sparsecholesky")
    tmp_in = system.K.mat.CreateColVector()
    tmp_out = system.K.mat.CreateColVector()
    free = system.free

    def kinv(x):
        x = np.asarray(x, float).ravel()
        a = tmp_in.FV().NumPy()
        a[:] = 0.0
        a[free] = x
        tmp_out.data = inv * tmp_in
        return np.array(tmp_out.FV().NumPy()[free])

    n = free.size
    op = spla.LinearOperator((n, n), matvec=kinv, dtype=float)
    k = int(min(n_modes, n - 2))
    try:
        # shift-invert about σ = 0 with the factor of K: OPinv = K⁻¹
        vals, vecs = spla.eigsh(Ksp, k=k, M=Msp, sigma=0.0, which="LM", OPinv=op, tol=1e-10)
    except Exception as exc:  # ARPACK errors
        raise FEMSolveError(f"the modal analysis did not converge: {exc}") from None
    order = np.argsort(vals)
    vals, vecs = vals[order], vecs[:, order]
    statics = [kinv(f) for f in loads.values()]
    cols = [vecs[:, i] for i in range(vecs.shape[1])] + statics
    V = _m_orthonormal(np.column_stack(cols), Msp)
    MV = Msp @ V
    Kr = V.T @ (Ksp @ V)
    Mr = V.T @ MV
    Cr = V.T @ (Csp @ V)
    Kr, Mr, Cr = (0.5 * (A + A.T) for A in (Kr, Mr, Cr))
    red = {name: V.T @ f for name, f in loads.items()}
    freqs = np.sqrt(np.maximum(vals, 0)) / (2 * math.pi)
    return RitzBasis(V=V, eigenfrequencies_hz=freqs, n_modes=k, Kr=Kr, Mr=Mr, Cr=Cr, loads=red,
                     seconds=time.perf_counter() - t0)


def _m_orthonormal(A: np.ndarray, M) -> np.ndarray:
    """Columns of A made M-orthonormal (twice-iterated Gram–Schmidt), dependent ones dropped."""
    out: list[np.ndarray] = []
    for j in range(A.shape[1]):
        x = A[:, j].copy()
        nrm0 = math.sqrt(max(x @ (M @ x), 0.0))
        if nrm0 == 0:
            continue
        for _ in range(2):
            for q in out:
                x -= (q @ (M @ x)) * q
        nrm = math.sqrt(max(x @ (M @ x), 0.0))
        if nrm > 1e-8 * nrm0:
            out.append(x / nrm)
    return np.column_stack(out)


def reduced_response(rb: RitzBasis, g_air: float, omega: np.ndarray, load: np.ndarray,
                     load_c: np.ndarray | None = None) -> np.ndarray:
    """Reduced coordinates q (n_freq, m) for load (m,) [+ iω load_c] at angular frequencies ω."""
    omega = np.atleast_1d(np.asarray(omega, float))
    out = np.empty((omega.size, rb.Kr.shape[0]), complex)
    for i, w in enumerate(omega):
        A = rb.Kr + 1j * w * rb.Cr + (-w * w + 1j * w * g_air) * rb.Mr
        f = load.astype(complex)
        if load_c is not None:
            f = f + 1j * w * load_c
        out[i] = np.linalg.solve(A, f)
    return out


def direct_response(system: MechanicalSystem, omega: float, load: np.ndarray,
                    load_c: np.ndarray | None = None) -> np.ndarray:
    """Full complex solve at one frequency (scipy sparse LU) — the check of the Ritz model."""
    import scipy.sparse.linalg as spla

    K = _sym_full(_scipy_matrix(system.K.mat, system.free))
    M = _sym_full(_scipy_matrix(system.M.mat, system.free))
    C = _sym_full(_scipy_matrix(system.C.mat, system.free))
    g = system.probe.air_damping
    A = (K + 1j * omega * C + (-omega**2 + 1j * omega * g) * M).tocsc()
    f = load.astype(complex) + (1j * omega * load_c if load_c is not None else 0)
    return spla.spsolve(A, f)
