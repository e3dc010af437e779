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
    relative_errors: bool = False,
) -> DESBSResult:
    """D-ESBS (trace, retrace, average) from a :func:`contrast_table` (or a table of means).
    ``free_end_um``: stage position of the free end; a zero beyond it is reported as
    ``beyond_free_end`` with its extrapolated distance, not as a position. ``relative_errors``: the
    contrast errors as weights, the scale from the residual scatter (see the comment below)."""
    pos = table["position"].values.astype(float)
    kinds = [k for k in ("trace", "retrace", "average") if f"contrast_{k}" in table]
    crossings, fits, grad, grad_se, sig, pct, var, resid = {}, {}, {}, {}, {}, {}, {}, {}
    notes = []
    for k in kinds:
        y = table[f"contrast_{k}"].values
        se = table[f"contrast_{k}_se"].values if f"contrast_{k}_se" in table else None
        # ``relative_errors``: the domain means' pixel-scatter errors include structure within the
        # domains that is the same at every position (10–20× the position-to-position scatter on
        # clean data); taken as weights only, with the scale from the residual scatter and the
        # degree's effect on the root added, the interval is ~20× narrower and covers ≈ 0.92 at 1 µm
        # steps, but under-covers (7 of 9) at 2 µm steps, where the local quadratic's misfit is not
        # random — so the stated errors remain the default.
        zc, fit = zero_crossing(pos, y, se, degree=degree, max_degree=max_degree, level=level,
                                extrapolate=extrapolate, bootstrap=bootstrap, relative_errors=relative_errors,
                                model_error=relative_errors)
        crossings[k], fits[k] = zc, fit
        if zc.position is None:
            grad[k] = grad_se[k] = sig[k] = pct[k] = var[k] = resid[k] = None
            notes.append(f"{k}: {zc.note}")
            continue
        x0 = zc.position
        g = float(fit.derivative(x0))
        gse = float(fit.derivative_std(x0))
        sfit = fit_poly(pos, table[f"signal_{k}"].values, None, degree="auto", max_degree=2)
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
