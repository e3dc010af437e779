"""D-ESBS from PPLN domain contrast (the equal-amplitude criterion of the paper).

The D-ESBS of trace, retrace and their average is the zero of a smooth fit of the domain
contrast C(x) (:mod:`.contrast`) versus position (:func:`nullspot.experiment.roots.zero_crossing`).
At the zero, the local contrast gradient is reported in pm/µm and normalised by the local signal
amplitude (|s_A| + |s_B|)/2 in %/µm, and the variation of the contrast across a Gaussian laser
spot of 1/e² diameter ``spot_um`` (default 4 µm) centred on the D-ESBS in % of the signal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import math

import numpy as np

from .contrast import read_contrast_table
from .jsonable import finite_or_none
from ..spot import spot_offsets, spot_weights
from .roots import PolyFit, ZeroCrossing, beyond_free_end, fit_poly, zero_crossing

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["DESBSResult", "d_esbs", "d_esbs_from_table"]


@dataclass
class DESBSResult:
    """D-ESBS of trace, retrace and their average, with gradients and spot variation."""

    crossings: dict[str, ZeroCrossing]
    fits: dict[str, PolyFit]
    gradient_pm_per_um: dict[str, float | None]
    gradient_se_pm_per_um: dict[str, float | None]
    signal_pm: dict[str, float | None]
    gradient_pct_per_um: dict[str, float | None]
    spot_variation_pct: dict[str, float | None]
    spot_residual_pm: dict[str, float | None]
    spot_um: float
    table: xr.Dataset
    notes: list[str] = field(default_factory=list)
    free_end_um: float | None = None  # stage position of the free end, when known

    def beyond_free_end(self, scan: str) -> dict:
        """:func:`nullspot.experiment.roots.beyond_free_end` of one scan's zero."""
        zc = self.crossings[scan]
        return beyond_free_end(zc.position, zc.ci, self.free_end_um)

    def _on_lever(self, scan: str) -> tuple[float | None, list[float] | None]:
        zc = self.crossings[scan]
        if self.beyond_free_end(scan)["beyond_free_end"] or zc.position is None:
            return None, None  # a zero beyond the free end is no position on the lever
        return zc.position, None if zc.ci is None else [float(v) for v in zc.ci]

    def to_dict(self) -> dict:
        """JSON-ready dict: D-ESBS per trace/retrace/average (µm, interval, inside span), gradients, spot variation."""
        d_um: dict = {}
        for k, zc in self.crossings.items():
            d_um[k], d_um[f"{k}_ci_um"] = self._on_lever(k)
            d_um[f"{k}_inside_span"] = bool(zc.inside_span)
            d_um[f"{k}_beyond_free_end"] = self.beyond_free_end(k)["beyond_free_end"]
        avg = "average"
        return {
            "d_esbs_um": d_um,
            "gradient_pm_per_um": self.gradient_pm_per_um.get(avg),
            "gradient_pct_per_um": self.gradient_pct_per_um.get(avg),
            "signal_pm": self.signal_pm.get(avg),
            "spot_diameter_um": self.spot_um,
            "spot_variation_pct": self.spot_variation_pct.get(avg),
            "free_end_um": self.free_end_um,
            "per_scan": {k: {"d_esbs_um": self._on_lever(k)[0], "ci_um": self._on_lever(k)[1],
                             **self.beyond_free_end(k),
                             "inside_span": bool(zc.inside_span), "note": zc.note,
                             "gradient_pm_per_um": self.gradient_pm_per_um[k],
                             "gradient_se_pm_per_um": self.gradient_se_pm_per_um[k],
                             "gradient_pct_per_um": self.gradient_pct_per_um[k],
                             "signal_pm": self.signal_pm[k],
                             "spot_variation_pct": self.spot_variation_pct[k],
                             "spot_residual_pm": self.spot_residual_pm[k]}
                         for k, zc in self.crossings.items()},
            "positions_um": [float(v) for v in self.table["position"].values],
            "contrast_pm": {k: [finite_or_none(v) for v in self.table[f"contrast_{k}"].values]
                            for k in self.crossings},
            "n_positions": int(self.table.sizes["position"]),
            "notes": list(self.notes),
        }


def d_esbs(
    table: xr.Dataset, *, spot_um: float = 4.0, degree: int | str = "auto", max_degree: int = 3,
    level: float = 0.95, extrapolate: float = 0.5, bootstrap: int = 0, free_end_um: float | None = None,
    relative_errors: bool = True, local_degree: int | str = 2, model_error: bool = False,
    exclude_truncated: bool = True, truncation_reach: float = 2.5, interval: str = "fieller",
) -> DESBSResult:
    """D-ESBS (trace, retrace, average) from a :func:`contrast_table` (or a table of means).

    The zero of each contrast is :func:`~.roots.zero_crossing` with, by default:

    * ``relative_errors=True`` — the contrast errors are weights only; the error scale is the
      residual scatter of the fit (Student-t interval on its degrees of freedom). The domain means'
      pixel-scatter errors include structure within the domains that is the same at every position
      (walls at the image edge, topography): 10–15× the position-to-position scatter on the
      virtual instrument, which made the interval that much too wide.
    * ``local_degree=2`` — the local fit around the zero is always a quadratic. Choosing a line or a
      quadratic from the same data (BIC) picks the line in the runs whose noise hides the
      curvature, and their roots are then biased by it (~1–2 standard errors at 2 µm steps, where
      the 8-point window spans 16 µm), while the interval ignores the choice.
    * ``free_end_um`` (stage position of the free end) given: positions whose spot reaches past the
      free end (within ``truncation_reach`` = 2.5 σ of ``spot_um`` of it, the reach of
      :func:`nullspot.spot.spot_offsets`) are left out of the fit of a zero that lies on the
      untruncated side (``exclude_truncated``): light beyond the end is not reflected, so the
      contrast bends there and a quadratic through the bend moves the root (+0.1–0.15 µm,
      displacement detection, a D-ESBS ≈ 3 µm from the end). A zero beyond the free end is reported
      as ``beyond_free_end`` with its extrapolated distance, not as a position.

    * ``interval="fieller"`` — the interval is the set of positions where the fitted contrast is
      not significantly different from zero (:func:`~.roots.fieller_interval`), not x0 ± q·se:
      where the contrast crosses zero shallowly (displacement detection near the free end, 4×
      noise) the slope's own error makes the root's distribution skewed and the symmetric delta
      interval under-covers.

    ``model_error``: add the change of the root with one degree more and with a narrower window to
    its error (see :func:`~.roots.zero_crossing`)."""
    pos_all = table["position"].values.astype(float)
    kinds = [k for k in ("trace", "retrace", "average") if f"contrast_{k}" in table]
    crossings, fits, grad, grad_se, sig, pct, var, resid = {}, {}, {}, {}, {}, {}, {}, {}
    notes = []
    reach = float(spot_offsets(spot_um, 2, truncation_reach)[-1])
    truncated = np.zeros(pos_all.size, bool)
    if exclude_truncated and free_end_um is not None and math.isfinite(free_end_um):
        truncated = pos_all > free_end_um - reach
    for k in kinds:
        y_all = table[f"contrast_{k}"].values
        have = np.isfinite(pos_all) & np.isfinite(y_all)
        measured = (float(pos_all[have].min()), float(pos_all[have].max())) if have.any() else None
        se_all = table[f"contrast_{k}_se"].values if f"contrast_{k}_se" in table else None
        fit_kw = dict(degree=degree, max_degree=max_degree, level=level, extrapolate=extrapolate,
                      bootstrap=bootstrap, relative_errors=relative_errors, local_degree=local_degree,
                      model_error=model_error, span=measured, interval=interval)
        use = np.ones(pos_all.size, bool)
        zc = fit = None
        if truncated.any() and (~truncated).sum() >= 4:
            # a zero on the untruncated side is fitted without the positions whose spot reaches past
            # the free end; which side is decided by that fit (one through the bend is biased toward
            # it), and a zero among them keeps them (the curve there is the truncated one)
            zc, fit = zero_crossing(pos_all[~truncated], y_all[~truncated],
                                    None if se_all is None else se_all[~truncated], **fit_kw)
            if zc.position is not None and zc.position <= free_end_um - reach:
                use = ~truncated
                notes.append(f"{k}: {int(truncated.sum())} position(s) within {reach:g} µm of the free end left "
                             "out of the contrast fit (their spot reaches past the end, where the contrast bends)")
            else:
                zc = fit = None
        if zc is None:
            zc, fit = zero_crossing(pos_all, y_all, se_all, **fit_kw)
        pos = pos_all[use]
        crossings[k], fits[k] = zc, fit
        if zc.position is None:
            grad[k] = grad_se[k] = sig[k] = pct[k] = var[k] = resid[k] = None
            notes.append(f"{k}: {zc.note}")
            continue
        x0 = zc.position
        g = float(fit.derivative(x0))
        gse = float(fit.derivative_std(x0))
        sfit = fit_poly(pos, table[f"signal_{k}"].values[use], None, degree="auto", max_degree=2)
        a = float(sfit(x0))
        offs = spot_offsets(spot_um, 201)
        w = spot_weights(offs, spot_um)
        cs = fit(x0 + offs)
        grad[k], grad_se[k], sig[k] = g, gse, a
        pct[k] = 100 * g / a if a > 0 else None
        var[k] = (100 * abs(float(fit(x0 + spot_um / 2) - fit(x0 - spot_um / 2))) / a) if a > 0 else None
        resid[k] = float(np.sum(w * cs))
        if not zc.inside_span:
            notes.append(f"{k}: D-ESBS outside the measured span, extrapolated")
        if beyond_free_end(x0, zc.ci, free_end_um)["beyond_free_end"]:
            notes.append(f"{k}: the zero lies {x0 - free_end_um:.3g} µm beyond the free end "
                         f"({free_end_um:g} µm): no blind spot on the lever")
    return DESBSResult(crossings, fits, grad, grad_se, sig, pct, var, resid, spot_um, table, notes,
                       free_end_um)


def d_esbs_from_table(source, **kw) -> DESBSResult:
    """:func:`read_contrast_table` then :func:`d_esbs`."""
    return d_esbs(read_contrast_table(source), **kw)
