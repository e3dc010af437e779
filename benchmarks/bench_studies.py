"""Studies and figures benchmark (issues #3, #13): wall/CPU times and ratios measured in this process.

- a 200-point stiffness sweep with operating points, serial (target ≤ 1 s), its pool speed-up, and the
  baseline of one operating-point evaluation at a time (the unbatched API) for the same 200 k1;
- the fold study (Fig. S13, 4 × 91 k1) and the rebound curve (Fig. S10a, 30 k2) batched, against
  the same studies called one stiffness at a time (the per-point path they replaced);
- every figure's CPU time split into computing its Dataset, drawing it and saving the PNG;
- `nullspot figures` for the whole set on the local pool (target ≤ 10 s on 2 cores) and serially,
  and `nullspot figures --from-nc` (redraw only).

The 3-D figure parts (Fig. 5, the FE overlays of S14a/S15) come from the fem3d cache when it holds
them; ``--fem3d-cold`` points the cache at an empty folder first and reports the cold cost.

    python benchmarks/bench_studies.py [--fem3d-cold] [--skip-figures]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

import numpy as np

import nullspot as ns
from nullspot.studies.benchmark import fold_study
from nullspot.studies.calibration import rebound_curve
from nullspot.studies.sweeps import SweepSpec, stiffness_sweep


def timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def cpu(fn):
    t = time.process_time()
    out = fn()
    return time.process_time() - t, out


def studies(probe) -> None:
    spec = SweepSpec(probe, ns.Contact(normal_stiffness=1.0, tip_model="cone-full"), "m4", k2_ratio=1.0, refine=False)
    k = np.geomspace(1e2, 1e6, 200)
    stiffness_sweep(spec, k[:5], workers=1)  # warm-up (imports, caches)
    t_serial = min(timed(lambda: stiffness_sweep(spec, k, workers=1)) for _ in range(2))
    t_pool = min(timed(lambda: stiffness_sweep(spec, k, workers=2, chunk_size=25)) for _ in range(2))
    t_single = timed(lambda: [ns.operating_points(probe, ns.Contact.isotropic(kk, tip_model="cone-full"), "m4")
                              for kk in k[::10]]) * 10
    k_fold = np.geomspace(1e2, 1e8, 91)
    t_fold = timed(lambda: fold_study(probe, k_fold))
    t_fold_one = timed(lambda: [fold_study(probe, [kk]) for kk in k_fold[::9]]) * 91 / len(k_fold[::9])
    k2 = np.geomspace(30, 1e5, 30)
    t_reb = timed(lambda: rebound_curve(probe, 1e5, k2, "k2"))
    t_reb_one = timed(lambda: [rebound_curve(probe, 1e5, [v], "k2") for v in k2[::3]]) * 3
    print(f"nullspot studies benchmark ({os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f})")
    print(f"  200-point k1 sweep, serial       : {t_serial:7.2f} s   (target <= 1 s)")
    print(f"  200-point k1 sweep, local pool   : {t_pool:7.2f} s   speed-up {t_serial / t_pool:5.2f}x")
    print(f"  same 200 points one at a time    : {t_single:7.2f} s   ratio unbatched/batched {t_single / t_serial:5.1f}")
    print(f"  fold study 4 x 91 k1, batched    : {t_fold:7.2f} s   one k1 per call {t_fold_one:6.2f} s  ratio {t_fold_one / t_fold:5.1f}")
    print(f"  rebound curve 30 k2, batched     : {t_reb:7.2f} s   one k2 per call {t_reb_one:6.2f} s  ratio {t_reb_one / t_reb:5.1f}")


def figures(fem3d_cold: bool) -> None:
    from nullspot.figures.registry import data, draw, missing_extra, names
    from nullspot.figures.render import redraw, render, save_png
    from nullspot.store import write_netcdf

    if fem3d_cold:
        os.environ["NULLSPOT_CACHE"] = tempfile.mkdtemp(prefix="nullspot-cache-")
    out = tempfile.mkdtemp()
    try:
        from pathlib import Path

        print(f"  per figure, CPU s (serial, in this process; cache {os.environ.get('NULLSPOT_CACHE', 'default')}):")
        print(f"    {'figure':8s} {'data':>7s} {'draw':>7s} {'save':>7s}")
        total = np.zeros(3)
        for name in names():
            if missing_extra(name):
                print(f"    {name:8s} skipped (extra {missing_extra(name)} not installed)")
                continue
            t_data, ds = cpu(lambda: data(name))
            t_draw, fig = cpu(lambda: draw(name, ds))
            t_save, _ = cpu(lambda: save_png(fig, Path(out) / f"{name}.png"))
            write_netcdf(ds, Path(out) / f"{name}.nc")
            total += (t_data, t_draw, t_save)
            print(f"    {name:8s} {t_data:7.2f} {t_draw:7.2f} {t_save:7.2f}")
        print(f"    {'total':8s} {total[0]:7.2f} {total[1]:7.2f} {total[2]:7.2f}")
        t_pool = timed(lambda: render(out))
        t_serial = timed(lambda: render(out, workers=1))
        t_redraw = timed(lambda: redraw(out))
        n = len(names())
        print(f"  nullspot figures ({n}), local pool: {t_pool:7.2f} s   (target <= 10 s on 2 cores)")
        print(f"  nullspot figures ({n}), serial    : {t_serial:7.2f} s   speed-up {t_serial / t_pool:5.2f}x")
        print(f"  nullspot figures --from-nc       : {t_redraw:7.2f} s   (redraw only)")
    finally:
        shutil.rmtree(out, ignore_errors=True)
        if fem3d_cold:
            shutil.rmtree(os.environ["NULLSPOT_CACHE"], ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fem3d-cold", action="store_true", help="measure the 3-D parts without their cache")
    ap.add_argument("--skip-figures", action="store_true")
    args = ap.parse_args()
    studies(ns.preset("multi75e-g"))
    if not args.skip_figures:
        figures(args.fem3d_cold)


if __name__ == "__main__":
    main()
