"""D-NS from the branches of a spectrogram.

Two estimates, both from smooth fits versus position so the answer does not sit on a grid point:

* **signed resonant response** (primary): the resonant peak R(x) of every position projected on
  a phase axis, so the resonant amplitude collapses and changes sign at the null; the D-NS is the
  zero of a weighted polynomial fit of this signed response. The axis is first the dominant one
  (θ = ½ arg Σ R²), then the direction of dR/dx at the null. A damped contact mode is complex:
  its phase turns along the lever, so R(x) ≈ A·(x − x_n) + iB near the null with a quadrature
  residue B; the projection on the global axis vanishes where that axis meets B, which at a low
  load (Q ≈ 90) is 0.05 µm from the minimum of |R|. On the axis of A it vanishes at the
  minimum of |R| itself (d|R|²/dx = 2 Re(R* dR/dx) = 0), the modal zero the paper calls the NS. Uses every position, including those where the
  resonance has vanished, and extrapolates beyond the span when the null lies outside it.
  With ≥ 12 positions the zero comes from a local quadratic over the positions nearest the null:
  the widest window (max(8, n/3) positions, down to 5) that the quadratic describes — χ² of the
  fit against the peaks' own errors not rejected at 5 % (:func:`_local_zero`). The lever's
  response is not a polynomial across the tip: the contact force bends the beam there (a jump of
  the shear), smoothed by the spot over ~±2 µm, and the displacement null lies 2–4 µm beyond the
  tip (in the overhang). A fixed 10-position window straddles that kink: on noiseless tunes its
  quadratic misses the modal zero by −1.3…−2.8 nm (1750–250 nN; the per-position peaks agree with
  the mode's residue to 1e-5 and a spline through them finds the zero to 0.1 nm), and at the
  default noise its χ²ᵣ of 20–30 inflated the interval to ~10× the spread of the estimates.
* **branch crossing**: where a smooth fit of the antiresonance branch meets the one of the
  resonance branch (their difference is fitted, so the interval includes both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import xarray as xr

from .errors import AnalysisError
from .phase_axis import dominant_phase_axis, signed_projection
from .roots import PolyFit, ZeroCrossing, beyond_free_end, fit_poly, zero_crossing

__all__ = ["DNSResult", "d_ns", "signed_response"]


def signed_response(branches: xr.Dataset, axis_rad: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Signed resonant response s(x), its standard error and the phase axis θ (deg).

    s = Re(R e^{−iθ}), positive at the first position; θ = ``axis_rad`` or the dominant axis.
    """
    R = branches["peak_re"].values + 1j * branches["peak_im"].values
    cov = branches["peak_cov"].values
    if R.size == 0:
        raise AnalysisError("no positions")
    theta = dominant_phase_axis(R) if axis_rad is None else float(axis_rad)
    s = signed_projection(R, theta)
    first = np.flatnonzero(np.abs(s) > 0)
    if first.size and s[first[0]] < 0:
        s, theta = -s, theta + np.pi
    u = np.array([np.cos(theta), np.sin(theta)])
    se = np.sqrt(np.maximum(np.einsum("i,kij,j->k", u, cov, u), 0.0))
    return s, se, float(np.degrees(theta))


GOF_LEVEL = 0.05  # the local quadratic describes the signed response unless its χ² is rejected at this level
MIN_LOCAL = 5  # fewest positions of the local window (a quadratic with 2 residual degrees of freedom)


def _local_zero(pos: np.ndarray, s: np.ndarray, se: np.ndarray, *, degree, **kw) -> tuple[ZeroCrossing, PolyFit, int]:
    """Zero of the signed response and the number of positions its fit used.

    Fewer than 12 positions: one fit over all of them (:func:`zero_crossing`'s own rule). Else
    the local fit over the positions nearest the null — a quadratic (``degree`` if given as a
    number) over the widest window of m = max(8, n/3) … :data:`MIN_LOCAL` positions whose χ² against the
    stated errors is not rejected at :data:`GOF_LEVEL` (module doc: a window straddling the tip's
    kink is biased, and its χ²ᵣ inflates the interval); when none passes, the widest one (its
    covariance inflated by χ²ᵣ as :func:`fit_poly` does)."""
    from scipy import stats

    if pos.size < 12:
        zc, fit = zero_crossing(pos, s, se, degree=degree, **kw)
        return zc, fit, pos.size
    widest = None
    for m in range(max(8, pos.size // 3), MIN_LOCAL - 1, -1):
        zc, fit = zero_crossing(pos, s, se, degree=degree, local=m, local_degree=2 if degree == "auto" else degree, **kw)
        if widest is None:
            widest = (zc, fit, m)
        if zc.position is None:
            break
        if fit.dof > 0 and stats.chi2.sf(fit.red_chi2 * fit.dof, fit.dof) >= GOF_LEVEL:
            return zc, fit, m
    return widest


def _near_null(pos: np.ndarray, x0: float, m: int) -> np.ndarray:
    """Indices of the ``m`` positions nearest to ``x0`` (those of the local zero fit)."""
    return np.sort(np.argsort(np.abs(pos - min(max(x0, pos.min()), pos.max())), kind="stable")[:m])


def _null_axis(branches: xr.Dataset, x0: float | None, se: np.ndarray, m: int) -> float | None:
    """arg dR/dx at ``x0`` from weighted fits of Re R and Im R over the ``m`` positions nearest to
    it (those of the local zero fit), or None when there is no zero or too few positions."""
    pos = branches["position"].values.astype(float)
    if x0 is None or pos.size < 4:
        return None
    R = branches["peak_re"].values + 1j * branches["peak_im"].values
    near = _near_null(pos, x0, max(m, 4))
    try:
        d = [fit_poly(pos[near], part[near], se[near], degree="auto", max_degree=2).derivative(x0)
             for part in (R.real, R.imag)]
    except AnalysisError:
        return None
    slope = complex(d[0], d[1])
    return float(np.angle(slope)) if np.isfinite(slope) and slope != 0 else None


def _axis_error_um(branches: xr.Dataset, zc: ZeroCrossing, theta_deg: float, m: int) -> float | None:
    """Standard error (µm) the estimated projection axis adds to the zero of the signed response.

    The axis θ = arg dR/dx is fitted from the same positions as the zero. Near the null
    R ≈ A·(x − x_n) + iB, so turning the axis by δθ moves the zero of Re(R e^{−iθ}) by
    δx = −q(x₀)·δθ / s'(x₀), with q = Im(R e^{−iθ}) the quadrature part (≈ B) and s' the slope of
    the signed response; δθ = δq'(x₀)/|s'(x₀)|, the error of the quadrature part's slope along
    the positions that fix the axis (the ``m`` of the local zero fit). Where those positions span
    a short stretch (an adaptive search's cluster round the null) δθ is large and this term
    dominates the interval.
    """
    pos = branches["position"].values.astype(float)
    if zc.position is None or not zc.slope or pos.size < 4:
        return None
    R = branches["peak_re"].values + 1j * branches["peak_im"].values
    theta = np.radians(theta_deg)
    q = (R * np.exp(-1j * theta)).imag
    u = np.array([-np.sin(theta), np.cos(theta)])
    q_se = np.sqrt(np.maximum(np.einsum("i,kij,j->k", u, branches["peak_cov"].values, u), 0.0))
    near = _near_null(pos, zc.position, max(m, 4))
    try:
        fit = fit_poly(pos[near], q[near], q_se[near], degree="auto", max_degree=2)
    except AnalysisError:
        return None
    x0 = zc.position
    err = float(abs(fit(x0)) * fit.derivative_std(x0) / zc.slope ** 2)
    return err if np.isfinite(err) else None


@dataclass
class DNSResult:
    """D-NS (µm, in the positions' coordinate) with interval and the branch-crossing estimate."""

    position_um: float | None
    ci_um: tuple[float, float] | None
    inside_span: bool
    method: str
    signed: ZeroCrossing
    branches: ZeroCrossing | None
    signed_fit: PolyFit
    gap_fit: PolyFit | None
    resonance_fit: PolyFit | None
    antiresonance_fit: PolyFit | None
    signed_response: np.ndarray
    signed_response_se: np.ndarray
    phase_axis_deg: float
    notes: list[str] = field(default_factory=list)
    free_end_um: float | None = None  # stage position of the free end, when known

    @property
    def beyond_free_end(self) -> bool | None:
        """The zero lies beyond the free end (None: free end or zero unknown)."""
        return beyond_free_end(self.position_um, self.ci_um, self.free_end_um)["beyond_free_end"]

    def to_dict(self) -> dict:
        """JSON-ready dict of the D-NS: position (µm), 95 % interval, inside-span flag and method
        (a zero beyond the free end: ``beyond_free_end`` with its distance, no position)."""
        beyond = beyond_free_end(self.position_um, self.ci_um, self.free_end_um)
        on_lever = not beyond["beyond_free_end"]  # a zero beyond the free end is no position on it
        return {
            "d_ns_um": self.position_um if on_lever else None,
            "d_ns_ci_um": None if self.ci_um is None or not on_lever else [float(v) for v in self.ci_um],
            **beyond,
            "free_end_um": self.free_end_um,
            "d_ns_inside_span": bool(self.inside_span),
            "d_ns_method": self.method,
            "d_ns_signed_response": self.signed.to_dict(),
            "d_ns_branch_crossing": None if self.branches is None else self.branches.to_dict(),
            "notes": list(self.notes),
        }


def d_ns(
    branches: xr.Dataset, *, degree: int | str = "auto", max_degree: int = 3,
    level: float = 0.95, extrapolate: float = 1.0, bootstrap: int = 0, free_end_um: float | None = None,
) -> DNSResult:
    """D-NS from fitted branches (see module doc). ``extrapolate``: accepted distance beyond the
    measured span in span lengths; ``bootstrap`` > 0: bootstrap interval instead of the delta method;
    ``free_end_um``: stage position of the free end — a zero beyond it is reported as
    ``beyond_free_end`` with its extrapolated distance, not as a position."""
    pos = branches["position"].values.astype(float)
    if pos.size < 2:
        raise AnalysisError(f"the D-NS needs at least 2 positions, have {pos.size}")
    s, se, theta = signed_response(branches)
    opts = {"degree": degree, "max_degree": max_degree, "level": level, "extrapolate": extrapolate,
            "bootstrap": bootstrap}
    zc, sfit, m = _local_zero(pos, s, se, **opts)
    on_null_axis = False
    for _ in range(2):  # re-project on the direction of dR/dx at the null (module doc)
        axis = _null_axis(branches, zc.position, se, m)
        if axis is None:
            break
        s, se, theta = signed_response(branches, axis)
        zc, sfit, m = _local_zero(pos, s, se, **opts)
        on_null_axis = True
    axis_se = _axis_error_um(branches, zc, theta, m) if on_null_axis else None
    if axis_se and zc.ci is not None and zc.stderr:  # the axis was estimated too: widen by its share
        total = math.hypot(zc.stderr, axis_se)
        grow = total / zc.stderr
        zc = replace(zc, stderr=total, ci=(zc.position - grow * (zc.position - zc.ci[0]),
                                           zc.position + grow * (zc.ci[1] - zc.position)),
                     note=f"{zc.note}; the error includes the projection axis's ({axis_se:.3g})")
    notes = []
    # branch crossing: fit f_ar − f_r where both exist, f_r smooth over valid positions
    fr = branches["resonance_hz"].values
    fr_se = branches["resonance_hz_se"].values
    fa = branches["antiresonance_hz"].values
    fa_se = branches["antiresonance_hz_se"].values
    okr = np.isfinite(fr) & np.isfinite(fr_se)
    oka = np.isfinite(fa) & np.isfinite(fa_se)
    bz = gfit = rfit = afit = None
    if okr.sum() >= 2:
        rfit = fit_poly(pos[okr], fr[okr], fr_se[okr], degree="auto", max_degree=2)
    if oka.sum() >= 2:
        afit = fit_poly(pos[oka], fa[oka], fa_se[oka], degree="auto", max_degree=max_degree)
    if rfit is not None and oka.sum() >= 2:
        gap = fa[oka] - rfit(pos[oka])
        gse = np.sqrt(fa_se[oka] ** 2 + rfit.std(pos[oka]) ** 2)
        try:
            bz, gfit = zero_crossing(pos[oka], gap, gse, degree=degree, max_degree=max_degree,
                                     level=level, extrapolate=extrapolate, bootstrap=bootstrap)
        except AnalysisError as exc:
            notes.append(f"branch crossing: {exc}")
    else:
        notes.append("branch crossing not estimated: fewer than 2 positions with both branches")
    if zc.position is None and bz is not None and bz.position is not None:
        main, method = bz, "branch crossing"
    else:
        main, method = zc, "signed resonant response"
    if bz is not None and bz.position is not None and zc.position is not None and zc.ci and bz.ci:
        if not (bz.ci[0] <= zc.ci[1] and zc.ci[0] <= bz.ci[1]):
            notes.append(f"the branch-crossing estimate {bz.position:.3g} µm disagrees with the "
                         f"signed-response estimate {zc.position:.3g} µm (intervals do not overlap)")
    if main.position is not None and not main.inside_span:
        notes.append("D-NS outside the measured span: extrapolated")
    if beyond_free_end(main.position, main.ci, free_end_um)["beyond_free_end"]:
        notes.append(f"the zero lies {main.position - free_end_um:.3g} µm beyond the free end "
                     f"({free_end_um:g} µm): no null spot on the lever")
    return DNSResult(
        position_um=main.position, ci_um=main.ci, inside_span=main.inside_span, method=method,
        signed=zc, branches=bz, signed_fit=sfit, gap_fit=gfit, resonance_fit=rfit,
        antiresonance_fit=afit, signed_response=s, signed_response_se=se, phase_axis_deg=theta,
        notes=notes, free_end_um=free_end_um,
    )

