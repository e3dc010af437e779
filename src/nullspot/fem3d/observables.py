"""Observables of a 3-D response with the beam model's conventions (:mod:`nullspot.nulls`).

Fields are sampled on the top surface along the lever centre line (lever-normal displacement z and
its slope ∂z/∂x). D-NS = min |z| in x/L ∈ [0.8, 1] at f_CR (piezo drive), S-NS = min |z′| in
[0.05, 0.9] at f_CR, D-ESBS / S-ESBS the same under the electrostatic drive at 30 kHz. A minimum
is ``interior`` when it is a local minimum of the sampled |F| strictly inside the window, refined by
a parabola through |F|² at the three nearest samples (|F|² is smooth where F passes near zero);
``boundary`` when the smallest value sits on the window edge; ``none`` when the response vanishes.
Depth = |F|min / max|F| over the lever. Rebound = |z(L)| / max|z| on resonance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..nulls import DISPLACEMENT_WINDOW, QUASISTATIC_HZ, SLOPE_WINDOW, NullPoint
from ..resonance import Resonance

__all__ = ["DISPLACEMENT_WINDOW", "QUASISTATIC_HZ", "SLOPE_WINDOW", "FEMOperatingPoints", "find_null", "rebound"]


def find_null(x_over_l: np.ndarray, field: np.ndarray, window: tuple[float, float], length_m: float,
              evaluate=None) -> NullPoint:
    """The minimum of |field| inside ``window`` (x/L) as a :class:`~nullspot.nulls.NullPoint`.

    ``evaluate(x_over_l_array) -> complex array`` (optional) refines an interior minimum by a few
    golden-section steps on the FE field itself instead of the parabola.
    """
    xs = np.asarray(x_over_l, float)
    a = np.abs(np.asarray(field))
    lever_max = float(a.max()) if a.size else 0.0
    if not (lever_max > 0 and np.all(np.isfinite(a))):
        return NullPoint(math.nan, math.nan, math.nan, "none")
    lo, hi = window
    sel = np.nonzero((xs >= lo - 1e-12) & (xs <= hi + 1e-12))[0]
    if sel.size < 3:
        return NullPoint(math.nan, math.nan, math.nan, "none")
    v = a[sel]
    gx = xs[sel]
    inner = np.zeros(v.size, bool)
    inner[1:-1] = (v[1:-1] < v[:-2]) & (v[1:-1] <= v[2:])
    L_um = length_m * 1e6
    if inner.any():
        cand = np.nonzero(inner)[0]
        best = None
        for i in cand:
            xm, fm = _parabola(gx[i - 1:i + 2], v[i - 1:i + 2] ** 2)
            if evaluate is not None:
                xm, fm = _golden(evaluate, gx[i - 1], gx[i + 1], xm)
            else:
                fm = math.sqrt(max(fm, 0.0))
            fm = min(fm, v[i]) if evaluate is None else fm
            if best is None or fm < best[1]:
                best = (xm, fm)
        xm, fm = best
        return NullPoint(float(xm), float((1 - xm) * L_um), float(fm / lever_max), "interior")
    i = int(np.argmin(v))
    return NullPoint(float(gx[i]), float((1 - gx[i]) * L_um), float(v[i] / lever_max), "boundary")


def _parabola(x3: np.ndarray, y3: np.ndarray) -> tuple[float, float]:
    (x0, x1, x2), (y0, y1, y2) = x3, y3
    d = (x0 - x1) * (x0 - x2) * (x1 - x2)
    if d == 0:
        return float(x1), float(y1)
    A = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d
    B = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d
    if A <= 0:
        return float(x1), float(y1)
    xm = -B / (2 * A)
    if not x0 <= xm <= x2:
        return float(x1), float(y1)
    C = y1 - A * x1 * x1 - B * x1
    return float(xm), float(A * xm * xm + B * xm + C)


def _golden(evaluate, a: float, b: float, x0: float, iters: int = 30) -> tuple[float, float]:
    gr = (math.sqrt(5) - 1) / 2
    c, d = b - gr * (b - a), a + gr * (b - a)
    fc, fd = (float(np.abs(evaluate(np.array([c])))[0]), float(np.abs(evaluate(np.array([d])))[0]))
    for _ in range(iters):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - gr * (b - a)
            fc = float(np.abs(evaluate(np.array([c])))[0])
        else:
            a, c, fc = c, d, fd
            d = a + gr * (b - a)
            fd = float(np.abs(evaluate(np.array([d])))[0])
    xm = 0.5 * (a + b)
    return xm, float(np.abs(evaluate(np.array([xm])))[0])


def rebound(z_on_resonance: np.ndarray) -> float:
    """|z(L)| / max|z| (the last sample is the free end)."""
    a = np.abs(np.asarray(z_on_resonance))
    return float(a[-1] / a.max()) if a.max() > 0 else math.nan


@dataclass(frozen=True)
class FEMOperatingPoints:
    """The 3-D counterpart of :class:`nullspot.nulls.OperatingPoints` (same JSON keys + mesh info)."""

    resonance: Resonance
    contact_x_over_l: float
    rebound: float
    d_ns: NullPoint
    s_ns: NullPoint
    d_esbs: NullPoint
    s_esbs: NullPoint
    quasistatic_hz: float
    cone_field: bool
    field_model: str
    eigenfrequencies_hz: tuple
    info: dict

    @property
    def separation_um(self) -> float:
        """D-NS − D-ESBS in µm from the end (positive: D-ESBS on the tip side); NaN unless both interior."""
        if self.d_ns.kind == "interior" and self.d_esbs.kind == "interior":
            return self.d_ns.from_end_um - self.d_esbs.from_end_um
        return math.nan

    def to_dict(self) -> dict:
        """The ``nullspot fem3d --json`` object: f_CR, Q, rebound, the four operating points and separations."""
        r = self.resonance
        q = r.q_factor if math.isfinite(r.q_factor) else None
        sep = self.separation_um
        d = {
            "model": "fem3d",
            "field_model": self.field_model,
            "cone_field": self.cone_field,
            "f_cr_hz": r.frequency,
            "f_undamped_hz": r.undamped_frequency,
            "q_factor": q,
            "contact_x_over_l": self.contact_x_over_l,
            "rebound": self.rebound,
            "quasistatic_hz": self.quasistatic_hz,
            "d_ns": self.d_ns.to_dict(),
            "s_ns": self.s_ns.to_dict(),
            "d_esbs": self.d_esbs.to_dict(),
            "s_esbs": self.s_esbs.to_dict(),
            "separation_um": sep if math.isfinite(sep) else None,
            "eigenfrequencies_hz": list(self.eigenfrequencies_hz),
        }
        d.update(self.info)
        return d
