"""End-to-end analyses behind the CLI: tune files → D-NS; images or a table → D-ESBS."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import xarray as xr

from .branches import fit_branches
from .contrast import contrast_table, screen_images
from .desbs import DESBSResult, d_esbs, d_esbs_from_table
from .dns import DNSResult, d_ns
from .io.files import load_images
from .io.ibw import SCANS
from .jsonable import finite_or_none
from .spectrogram import spectrogram_from_files

__all__ = ["SweepResult", "analyze_contrast", "analyze_sweep", "to_netcdf"]


@dataclass
class SweepResult:
    """One laser sweep analysed: spectrogram, per-position branch fits and the D-NS (:func:`analyze_sweep`)."""
    spectrogram: xr.Dataset
    branches: xr.Dataset
    dns: DNSResult
    skipped: list[dict] = field(default_factory=list)
    load_nn: float = math.nan

    def to_dict(self) -> dict:
        """The ``nullspot analyze-sweep --json`` object: per-position branches and the D-NS."""
        b = self.branches
        d = {
            "positions_um": [float(v) for v in b["position"].values],
            "resonance_hz": [finite_or_none(v) for v in b["resonance_hz"].values],
            "antiresonance_hz": [finite_or_none(v) for v in b["antiresonance_hz"].values],
        }
        d.update(self.dns.to_dict())
        d.update({
            "n_positions": int(b.sizes["position"]),
            "skipped": list(self.skipped),
            "q_factor": [finite_or_none(v) for v in b["q_factor"].values],
            "antiresonance_status": [str(v) for v in b["antiresonance_status"].values],
            "signed_response": [float(v) for v in self.dns.signed_response],
            "load_nN": finite_or_none(self.load_nn),
            "position_source": self.spectrogram.attrs.get("position_source"),
        })
        return d


def analyze_sweep(
    paths: Sequence[str | Path], *, log: str | Path | None = None,
    positions_um: Sequence[float] | None = None, to_metres: bool = False,
    invols_m_per_v: float | None = None, bootstrap: int = 0, extrapolate: float = 1.0,
    positions_from: str | None = None, free_end_um: float | None = None,
) -> SweepResult:
    """Read tunes, build the spectrogram, fit the branches, locate the D-NS.

    ``positions_from``: which source wins when file names and log disagree (None: an error;
    :func:`nullspot.experiment.io.collect_files`); ``free_end_um``: stage position of the free end
    (see :func:`nullspot.experiment.dns.d_ns`)."""
    spec, sf = spectrogram_from_files(paths, log=log, positions_um=positions_um,
                                      to_metres=to_metres, invols_m_per_v=invols_m_per_v,
                                      positions_from=positions_from)
    br = fit_branches(spec)
    res = d_ns(br, bootstrap=bootstrap, extrapolate=extrapolate, free_end_um=free_end_um)
    return SweepResult(spec, br, res, sf.skipped, spec.attrs.get("load_nN", math.nan))


def analyze_contrast(
    paths: Sequence[str | Path], *, positions_um: Sequence[float] | None = None,
    log: str | Path | None = None, mask: np.ndarray | None = None, spot_um: float = 4.0,
    projection: str = "axis", bootstrap: int = 0, positions_from: str | None = None,
    free_end_um: float | None = None,
) -> tuple[DESBSResult, list[dict]]:
    """.ibw images (or one CSV table of per-domain means) → D-ESBS; returns (result, skipped).

    ``positions_from`` as for :func:`analyze_sweep`."""
    ps = [Path(p) for p in paths]
    if len(ps) == 1 and ps[0].suffix.lower() in (".csv", ".tsv", ".txt") and ps[0].is_file():
        return d_esbs_from_table(ps[0], spot_um=spot_um, bootstrap=bootstrap, free_end_um=free_end_um), []
    images, pos, skipped = load_images(ps, positions_um=positions_um, log=log,
                                       positions_from=positions_from)
    images, pos, rejected, labels = screen_images(images, pos)
    tab = contrast_table(images, pos, mask=mask, projection=projection, labels=labels)
    res = d_esbs(tab, spot_um=spot_um, bootstrap=bootstrap, free_end_um=free_end_um)
    if list(tab.attrs.get("scans", [])) != list(SCANS):
        only = ", ".join(tab.attrs.get("scans", []))
        res.notes.append(f"only {only} layers in the images: the 'average' is the {only} alone "
                         "(the friction offset is not cancelled)")
    return res, skipped + rejected


def to_netcdf(result: SweepResult, path: str | Path) -> Path:
    """Write spectrogram and branches to one netCDF file (complex response as re/im parts)."""
    spec = result.spectrogram
    ds = xr.Dataset({
        "amplitude": spec["amplitude"], "phase": spec["phase"],
        "response_re": spec["response"].real, "response_im": spec["response"].imag,
    })
    for k, v in result.branches.data_vars.items():
        if v.dtype == object:
            ds[k] = v.astype(str)
        elif v.dtype == bool:
            ds[k] = v.astype("int8")
        else:
            ds[k] = v
    ds["signed_response"] = ("position", result.dns.signed_response)
    ds["signed_response_se"] = ("position", result.dns.signed_response_se)
    attrs = {"d_ns_um": result.dns.position_um if result.dns.position_um is not None else float("nan"),
             "d_ns_method": result.dns.method, "d_ns_inside_span": int(result.dns.inside_span)}
    if result.dns.ci_um:
        attrs["d_ns_ci_um"] = list(result.dns.ci_um)
    attrs["sources"] = "\n".join(spec.attrs.get("sources", []))
    ds.attrs.update(attrs)
    path = Path(path)
    engine = None
    try:
        import netCDF4  # noqa: F401
    except ImportError:
        try:
            import h5netcdf  # noqa: F401
            engine = "h5netcdf"
        except ImportError:
            engine = "scipy"
    from ..atomic import atomic_output

    with atomic_output(path, option="--out") as tmp:  # whole file or none, never a truncated .nc
        ds.to_netcdf(tmp, engine=engine)
    return path
