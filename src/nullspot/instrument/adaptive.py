"""Adaptive D-NS search: choose each next laser position where it shrinks the interval fastest.

Start from a few positions spread over the span; after each tune, re-fit the branches and the
D-NS. The next position goes where the signed resonant response is least constrained near the
current estimate — alternately just inside either end of the current confidence interval (the
zero crossing is pinned best by points that straddle it). Every position lies on the stage grid
(``lo + k·stage_resolution_um`` of the instrument) and none is measured twice, so the search never
asks for a step finer than the stage resolves and spreads outward on that grid instead of piling
points on one spot. Stop when the interval is narrower than ``tol_um``, the position budget is
spent or every grid position near the estimate has been measured.
"""

from __future__ import annotations

import math
import numpy as np

from ..errors import ParameterError
from ..experiment.branches import fit_branches
from ..experiment.dns import d_ns
from ..experiment.errors import AnalysisError
from ..experiment.io import read_tune
from ..experiment.spectrogram import spectrogram
from .protocol import DEFAULT_STAGE_RESOLUTION_UM, Instrument, reachable_position
from .workflow import locate_resonance


def adaptive_d_ns(inst: Instrument, load_nn: float, span_um: tuple[float, float], *, tol_um: float = 0.2,
                  start_points: int = 5, max_points: int = 30, tune_points: int = 1000,
                  tune_half_width_hz: float = 60e3, locate_window_hz: tuple[float, float] = (150e3, 800e3),
                  folder=None) -> dict:
    """Acquire tunes adaptively until the D-NS interval is below ``tol_um``; returns the history."""
    lo, hi = span_um
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ParameterError(f"span must satisfy START < END, got {span_um}")
    if tol_um <= 0 or start_points < 3 or max_points < start_points:
        raise ParameterError("need tol_um > 0, start_points ≥ 3 and max_points ≥ start_points")
    inst.set_load(load_nn)
    inst.move_laser(lo)
    fc = locate_resonance(inst, *locate_window_hz)
    f_lo, f_hi = max(fc - tune_half_width_hz, 1.0), fc + tune_half_width_hz
    tunes: list = []
    pos: list[float] = []

    def measure(p: float) -> None:
        inst.move_laser(p)
        t = inst.acquire_tune(f_lo, f_hi, tune_points, None)
        if folder is not None:
            from ..atomic import write_with
            from .workflow import tune_file_writer

            path = write_with(folder / f"Tune_Adaptive_X{int(round(p * 1000)):03d}_L{int(load_nn)}nN_{len(pos):04d}.txt",
                              tune_file_writer(t))
            tunes.append(read_tune(path))
        else:
            import xarray as xr

            tunes.append(xr.Dataset({"amplitude": ("frequency", t.amplitude_v), "phase": ("frequency", t.phase_deg)},
                                    coords={"frequency": t.frequency_hz}))
        pos.append(float(p))

    res_um = float(getattr(inst, "stage_resolution_um", DEFAULT_STAGE_RESOLUTION_UM))
    if not (math.isfinite(res_um) and res_um > 0):
        raise ParameterError(f"the instrument's stage_resolution_um must be a positive number, got {res_um!r}")
    n_grid = int(math.floor((hi - lo) / res_um + 1e-9))

    def free_grid_point(p: float, side: int) -> float | None:
        """The stage-grid position (lo + k·resolution) nearest to p not yet measured, searching
        toward ``side`` first: no step finer than the stage resolves, no position twice."""
        k0 = min(max(int(round((p - lo) / res_um)), 0), n_grid)
        for j in range(n_grid + 1):
            for k in ((k0 + side * j, k0 - side * j) if j else (k0,)):
                q = lo + k * res_um
                if 0 <= k <= n_grid and all(abs(q - t) > 0.5 * res_um for t in pos):
                    return float(q)
        return None

    def place(p: float, side: int = 1) -> float | None:
        q = free_grid_point(p, side)
        # a replay offers only its recorded positions
        return None if q is None else reachable_position(inst, q, pos, (lo, hi))

    for p in np.linspace(lo, hi, start_points):
        p = place(float(p))
        if p is not None:
            measure(p)
    history = []
    side = 1
    while True:
        try:
            res = d_ns(fit_branches(spectrogram(tunes, pos)))
            est, ci = res.position_um, res.ci_um
        except AnalysisError:
            est, ci = None, None
        width = None if ci is None else float(ci[1] - ci[0])
        history.append({"n_positions": len(pos), "d_ns_um": est, "ci_um": None if ci is None else list(ci),
                        "width_um": width})
        if width is not None and width < tol_um:
            break
        if len(pos) >= max_points:
            break
        if est is None or not (lo <= est <= hi):
            gaps = np.diff(np.sort(pos))
            i = int(np.argmax(gaps))
            nxt = float(np.sort(pos)[i] + gaps[i] / 2)
        else:
            half = 0.5 * (width if width is not None else (hi - lo) / 4)
            nxt = float(np.clip(est + side * max(0.5 * half, 0.25), lo, hi))
            side = -side
        nxt = place(nxt, -side)
        if nxt is None:
            break  # every position the instrument offers in the span has been measured
        measure(nxt)
    return {"load_nN": load_nn, "positions_um": pos, "history": history, "d_ns_um": history[-1]["d_ns_um"],
            "d_ns_ci_um": history[-1]["ci_um"], "converged": history[-1]["width_um"] is not None
            and history[-1]["width_um"] < tol_um, "n_positions": len(pos)}
