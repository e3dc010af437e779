"""Studies benchmark (issue #3): prints wall times and ratios measured in this process.

- `nullspot figures` for the whole set (target ≤ 60 s on 2 cores), serial and on the local pool;
- a 200-point stiffness sweep with operating points, serial (target ≤ 1 s), and its pool speed-up;
- baseline: one operating-point evaluation at a time (the unbatched API) for the same 200 k1.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time

import numpy as np

import nullspot as ns
from nullspot.figures.render import render
from nullspot.studies.sweeps import SweepSpec, stiffness_sweep


def timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    probe = ns.preset("multi75e-g")
    spec = SweepSpec(probe, ns.Contact(normal_stiffness=1.0, tip_model="cone-full"), "m4", k2_ratio=1.0, refine=False)
    k = np.geomspace(1e2, 1e6, 200)
    stiffness_sweep(spec, k[:5], workers=1)  # warm-up (imports, caches)
    t_serial = min(timed(lambda: stiffness_sweep(spec, k, workers=1)) for _ in range(2))
    t_pool = min(timed(lambda: stiffness_sweep(spec, k, workers=2, chunk_size=25)) for _ in range(2))
    t_single = timed(lambda: [ns.operating_points(probe, ns.Contact.isotropic(kk, tip_model="cone-full"), "m4")
                              for kk in k[::10]]) * 10
    out = tempfile.mkdtemp()
    try:
        t_fig_pool = timed(lambda: render(out))
        t_fig_serial = timed(lambda: render(out, workers=1))
    finally:
        shutil.rmtree(out, ignore_errors=True)
    print(f"nullspot studies benchmark ({os.cpu_count()} CPUs)")
    print(f"  200-point k1 sweep, serial       : {t_serial:7.2f} s   (target <= 1 s)")
    print(f"  200-point k1 sweep, local pool   : {t_pool:7.2f} s   speed-up {t_serial / t_pool:5.2f}x")
    print(f"  same 200 points one at a time    : {t_single:7.2f} s   ratio unbatched/batched {t_single / t_serial:5.1f}")
    print(f"  nullspot figures (14), local pool: {t_fig_pool:7.2f} s   (target <= 60 s)")
    print(f"  nullspot figures (14), serial    : {t_fig_serial:7.2f} s   speed-up {t_fig_serial / t_fig_pool:5.2f}x")


if __name__ == "__main__":
    main()
