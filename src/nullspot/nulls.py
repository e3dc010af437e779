"""Operating points of Table 1: D-NS, S-NS (on resonance) and D-ESBS, S-ESBS (quasistatic).

Each is the minimum of |z| (displacement) or |z′| (slope) inside a search window, found on a grid
and refined by a safeguarded Newton iteration on d|F|²/dx = 2 Re(F̄ F′) using the closed-form
derivatives, so it does not sit on a grid point. A minimum is ``interior`` when it is a local
minimum strictly inside the window (and, for the slope, not the kink of |z′| at x_c, where z″
jumps); ``boundary`` when the smallest value in the window sits on its edge (e.g. a null pushed
out through the free end); ``none`` when the drive produces no response in the window.
Depth = |F|min / max|F| over the whole lever at that frequency.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .contact import Contact
from .drive import unit_amplitudes
from .errors import ParameterError
from .probe import Probe
from .resonance import PIEZO_UNIT, Resonance, resonances
from .solver import BeamModel

#: Default search windows in x/L (issue #2): displacement near the tip, slope over the body.
DISPLACEMENT_WINDOW = (0.8, 1.0)
SLOPE_WINDOW = (0.05, 0.9)
#: Default quasistatic frequency for the electrostatic blind spots (Methods), Hz.
QUASISTATIC_HZ = 30e3
#: Grid points over the lever (Table S1, Npts = 600).
GRID_POINTS = 600

ES_UNIT = unit_amplitudes("electrostatic")


@dataclass(frozen=True)
class NullPoint:
    """One operating point: position, depth and kind (numbers are NaN when kind is ``none``)."""

    x_over_l: float
    from_end_um: float
    depth: float
    kind: str  # "interior" | "boundary" | "none"

    def to_dict(self) -> dict:
        """JSON-ready dict (NaN → None)."""
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d


@dataclass(frozen=True)
class OperatingPoints:
    """Resonance, rebound and the four operating points of one contact."""

    model: str
    tip_model: str
    resonance: Resonance
    contact_x_over_l: float
    rebound: float
    d_ns: NullPoint
    s_ns: NullPoint
    d_esbs: NullPoint
    s_esbs: NullPoint
    quasistatic_hz: float

    @property
    def separation_um(self) -> float:
        """D-NS − D-ESBS in µm from the free end (> 0: D-ESBS nearer the end); NaN unless both interior."""
        if self.d_ns.kind == "interior" and self.d_esbs.kind == "interior":
            return self.d_ns.from_end_um - self.d_esbs.from_end_um
        return math.nan

    def to_dict(self) -> dict:
        """The JSON object of the ``operating-points`` CLI contract."""
        return {
            "model": self.model,
            "tip_model": self.tip_model,
            "f_cr_hz": self.resonance.frequency,
            "f_undamped_hz": self.resonance.undamped_frequency,
            "q_factor": self.resonance.q_factor if math.isfinite(self.resonance.q_factor) else None,
            "contact_x_over_l": self.contact_x_over_l,
            "rebound": self.rebound,
            "quasistatic_hz": self.quasistatic_hz,
            "d_ns": self.d_ns.to_dict(),
            "s_ns": self.s_ns.to_dict(),
            "d_esbs": self.d_esbs.to_dict(),
            "s_esbs": self.s_esbs.to_dict(),
        }


def _check_window(name: str, w: tuple[float, float]) -> tuple[float, float]:
    a, b = float(w[0]), float(w[1])
    if not (math.isfinite(a) and math.isfinite(b) and 0.0 <= a < b <= 1.0):
        raise ParameterError(f"{name} must satisfy 0 ≤ start < end ≤ 1 (in x/L), got ({a:g}, {b:g})")
    return a, b


def _refine(bm, omega, x0, lo, hi, amps, order, iters=40):
    """Safeguarded Newton on g = Re(F̄ F′) for F = z^(order); vectorised over entries."""
    x, lo, hi = (np.array(v, float) for v in (x0, lo, hi))
    sol = bm.pointwise(omega, amps, x.shape)

    def g_and_dg(xx):
        f = sol.eval(xx)
        F, dF, d2F = f[order], f[order + 1], f[order + 2]
        L = bm.probe.length
        g = np.real(np.conj(F) * dF) * L
        dg = (np.abs(dF) ** 2 + np.real(np.conj(F) * d2F)) * L * L
        return g, dg

    glo, _ = g_and_dg(lo)
    ghi, _ = g_and_dg(hi)
    bracketed = (glo < 0) & (ghi > 0)
    for _ in range(iters):
        g, dg = g_and_dg(x)
        lo = np.where(bracketed & (g < 0), x, lo)
        hi = np.where(bracketed & (g > 0), x, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = x - g / dg
        bad = ~np.isfinite(xn) | (xn < lo) | (xn > hi) | (dg <= 0)
        xn = np.where(bad, 0.5 * (lo + hi), xn)
        conv = np.abs(xn - x) < 1e-12
        x = xn
        if np.all(conv):
            break
    return x


def _find(bm, omega, grid, values, lever_max, window, amps, order, kink):
    """Locate the minimum of |F| in ``window`` for each batch row. Returns (x, |F|min, kind)."""
    nb = values.shape[0]
    a, b = window
    sel = np.nonzero((grid >= a - 1e-12) & (grid <= b + 1e-12))[0]
    gx = grid[sel]
    v = values[:, sel]
    x_out = np.full(nb, np.nan)
    f_out = np.full(nb, np.nan)
    kind = np.array(["none"] * nb, dtype=object)
    inner = np.zeros_like(v, bool)
    inner[:, 1:-1] = (v[:, 1:-1] < v[:, :-2]) & (v[:, 1:-1] <= v[:, 2:])
    if kink is not None:
        inner &= np.abs(gx - kink)[None, :] > 1e-12
    good = (lever_max > 0) & np.all(np.isfinite(v), axis=1)
    rows_i, cols_i = np.nonzero(inner & good[:, None])
    if rows_i.size:
        sub, om = _rows(bm, omega, nb, rows_i)
        xr = _refine(sub, om, gx[cols_i], gx[cols_i - 1], gx[cols_i + 1], amps, order)
        fr = np.abs(sub.point_fields(om, xr, amps)[order])
        for r, xx, ff in zip(rows_i, xr, fr):
            if kind[r] == "none" or ff < f_out[r]:
                x_out[r], f_out[r], kind[r] = xx, ff, "interior"
    # a minimum inside the first or last grid interval shows up as an edge minimum on the grid:
    # look at the sign of d|F|²/dx at that edge before calling it a boundary minimum
    rest = np.nonzero(good & (kind == "none"))[0]
    if rest.size and gx.size >= 2:
        edge = np.array([int(np.argmin(v[r])) for r in rest])
        at_edge = (edge == 0) | (edge == gx.size - 1)
        rows_e, idx_e = rest[at_edge], edge[at_edge]
        if rows_e.size:
            sub, om = _rows(bm, omega, nb, rows_e)
            f = sub.point_fields(om, gx[idx_e], amps)
            g = np.real(np.conj(f[order]) * f[order + 1])
            inward = np.where(idx_e == 0, g < 0, g > 0)
            if np.any(inward):
                rr, ii = rows_e[inward], idx_e[inward]
                lo = np.where(ii == 0, gx[0], gx[-2])
                hi = np.where(ii == 0, gx[1], gx[-1])
                sub, om = _rows(bm, omega, nb, rr)
                xr = _refine(sub, om, 0.5 * (lo + hi), lo, hi, amps, order)
                fr = np.abs(sub.point_fields(om, xr, amps)[order])
                for r, xx, ff, l_, h_ in zip(rr, xr, fr, lo, hi):
                    if l_ + 1e-12 < xx < h_ - 1e-12 and ff <= v[r].min():
                        x_out[r], f_out[r], kind[r] = xx, ff, "interior"
    for r in np.nonzero(good & (kind == "none"))[0]:
        i = int(np.argmin(v[r]))
        x_out[r], f_out[r], kind[r] = gx[i], v[r, i], "boundary"
    return x_out, f_out, kind


def _rows(bm, omega, nb, rows):
    """The beam and frequencies restricted to some batch rows (the whole beam when unbatched)."""
    from .resonance import _subset

    if nb == 1:
        return bm, omega
    return _subset(bm, rows), (omega[rows] if np.ndim(omega) else omega)


def operating_points_batch(
    bm: BeamModel,
    quasistatic_hz: float = QUASISTATIC_HZ,
    displacement_window: tuple[float, float] = DISPLACEMENT_WINDOW,
    slope_window: tuple[float, float] = SLOPE_WINDOW,
    grid_points: int = GRID_POINTS,
) -> list[OperatingPoints]:
    """Resonance and operating points for every batch entry of ``bm``."""
    dwin = _check_window("displacement_window", displacement_window)
    swin = _check_window("slope_window", slope_window)
    qs = float(quasistatic_hz)
    if not (math.isfinite(qs) and qs > 0):
        raise ParameterError(f"quasistatic_hz must be a positive frequency, got {quasistatic_hz!r}")
    bm.check_frequencies(2 * np.pi * np.array([qs]))
    res = resonances(bm)
    nb = len(res)
    fcr = np.array([r.frequency for r in res])
    xc = bm.layout.contact
    grid = np.unique(np.concatenate([np.linspace(0.0, 1.0, grid_points + 1), [xc], dwin, swin]))
    om_r = 2 * np.pi * fcr
    om_q = np.full(nb, 2 * np.pi * qs)
    # fields on the grid: resonance (piezo) and quasistatic (electrostatic), orders 0 and 1
    fr = bm.fields(om_r[:, None] if nb > 1 else om_r, grid, PIEZO_UNIT[None], orders=(0, 1))
    fq = bm.fields(om_q[:, None] if nb > 1 else om_q[:1], grid, ES_UNIT[None], orders=(0, 1))

    def rows(a):  # (nb, [1,] 1, nx) -> (nb, nx)
        return np.abs(a).reshape(nb, -1)

    zr, sr, zq, sq = rows(fr[0]), rows(fr[1]), rows(fq[0]), rows(fq[1])
    om_r_b = om_r if nb > 1 else om_r[0]
    om_q_b = om_q if nb > 1 else om_q[0]
    out_pts = {}
    for key, vals, om, amps, order, win, kink in (
        ("d_ns", zr, om_r_b, PIEZO_UNIT, 0, dwin, None),
        ("s_ns", sr, om_r_b, PIEZO_UNIT, 1, swin, xc),
        ("d_esbs", zq, om_q_b, ES_UNIT, 0, dwin, None),
        ("s_esbs", sq, om_q_b, ES_UNIT, 1, swin, xc),
    ):
        lever_max = vals.max(axis=1)
        x, f, kind = _find(bm, om, grid, vals, lever_max, win, amps, order, kink)
        out_pts[key] = (x, f / np.where(lever_max > 0, lever_max, 1), kind)
    rebound = zr[:, -1] / zr.max(axis=1)
    L_um = bm.probe.length * 1e6
    results = []
    for i in range(nb):
        pts = {}
        for key, (x, d, kind) in out_pts.items():
            if kind[i] == "none":
                pts[key] = NullPoint(math.nan, math.nan, math.nan, "none")
            else:
                pts[key] = NullPoint(float(x[i]), float((1 - x[i]) * L_um), float(d[i]), str(kind[i]))
        results.append(OperatingPoints(model=bm.model, tip_model=bm.tip_model, resonance=res[i],
                                       contact_x_over_l=xc, rebound=float(rebound[i]), quasistatic_hz=qs, **pts))
    return results


def operating_points(
    probe: Probe,
    contact: Contact,
    model: str = "m3",
    *,
    quasistatic_hz: float = QUASISTATIC_HZ,
    overhang_width_ratio: float = 1.0,
    displacement_window: tuple[float, float] = DISPLACEMENT_WINDOW,
    slope_window: tuple[float, float] = SLOPE_WINDOW,
) -> OperatingPoints:
    """f_CR, Q, rebound and D-NS, S-NS, D-ESBS, S-ESBS of one probe and contact (Table 1)."""
    bm = BeamModel(probe, contact, model, overhang_width_ratio)
    return operating_points_batch(bm, quasistatic_hz, displacement_window, slope_window)[0]
