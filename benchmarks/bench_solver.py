"""Solver benchmark (issue #2): prints timings and ratios against baselines run in this process.

- field map: Multi75E-G, m3, piezo + electrostatic drive, 600 positions × 2000 frequencies;
- operating points: f_CR + D-NS, S-NS, D-ESBS, S-ESBS per stiffness, batched over a k grid and one
  at a time;
- baselines: the same map and the same per-stiffness work done by the test suite's independent
  Hermite FE beam (tests/reference), reported as ratios.

Run: python benchmarks/bench_solver.py   (single-threaded BLAS is forced for one-core figures)
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # for tests.reference

import nullspot as ns  # noqa: E402


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    probe = ns.preset("multi75e-g")
    contact = ns.Contact(normal_stiffness=1500.0)
    drive = ns.Drive.piezo() + ns.Drive.body_electrostatic(3.0, 1.0)
    x = np.linspace(0, probe.length, 600)
    f = np.linspace(10e3, 700e3, 2000)

    t_map = best_of(lambda: ns.solve(probe, contact, drive, f, x, "m3", orders=(0, 1)))
    t_map4 = best_of(lambda: ns.solve(probe, contact, drive, f, x, "m3"))
    tracemalloc.start()
    ns.solve(probe, contact, drive, f, x, "m3", orders=(0, 1))
    peak_map = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()

    ks = np.geomspace(1e2, 1e6, 200)
    bm = ns.BeamModel(probe, ns.Contact.isotropic(1e4), "m4", normal_stiffness=ks, lateral_stiffness=ks)
    t_batch = best_of(lambda: ns.operating_points_batch(bm), repeat=2) / ks.size
    t_single = best_of(lambda: [ns.operating_points(probe, ns.Contact.isotropic(k), "m4") for k in ks[::20]],
                       repeat=2) / ks[::20].size

    # baselines: the test suite's independent Hermite FE (64 elements + Richardson)
    from tests.reference.beam_spec import BeamSpec
    from tests.reference.hermite_fe import fe_min_position, fe_solve

    spec = BeamSpec(L=probe.length, EI=probe.flexural_rigidity, m=probe.lever_mass, g=probe.air_damping,
                    delta_x=probe.tip_setback, H=probe.tip_height, phi=probe.tilt, k1=1500.0, c1=20e-6,
                    d1=3e-12, w=probe.width, vac_dv=3.0)
    f_sub = f[::100]  # 20 frequencies, scaled up to 2000
    t_fe = best_of(lambda: [fe_solve(spec, 2 * math.pi * ff).eval(x) for ff in f_sub], repeat=1)
    t_fe_map = t_fe * f.size / f_sub.size
    ops = ns.operating_points(probe, contact, "m3")
    w_cr, w_q = 2 * math.pi * ops.resonance.frequency, 2 * math.pi * 30e3
    L = probe.length

    def fe_points():  # the four minima by FE (resonance frequency taken as given)
        fe_min_position(spec, w_cr, (0.8 * L, L), "z")
        fe_min_position(spec, w_cr, (0.05 * L, 0.9 * L), "dz")
        fe_min_position(spec.replace(d1=0.0), w_q, (0.8 * L, L), "z")
        fe_min_position(spec.replace(d1=0.0), w_q, (0.05 * L, 0.9 * L), "dz")

    t_fe_points = best_of(fe_points, repeat=1)

    print("nullspot solver benchmark (one core)")
    print(f"  field map 600 x 2000, z and z'     : {t_map * 1e3:8.1f} ms   (target <= 200 ms)   peak {peak_map:.0f} MiB")
    print(f"  field map 600 x 2000, z..z'''      : {t_map4 * 1e3:8.1f} ms")
    print(f"  Hermite FE, same map (extrapolated): {t_fe_map * 1e3:8.1f} ms   ratio FE/closed form = {t_fe_map / t_map:7.1f}")
    print(f"  f_CR + 4 operating points, batched : {t_batch * 1e3:8.2f} ms per stiffness (200 k*, target <= 2 ms)")
    print(f"  f_CR + 4 operating points, single  : {t_single * 1e3:8.2f} ms per stiffness")
    print(f"  Hermite FE, 4 minima only          : {t_fe_points * 1e3:8.2f} ms   ratio FE/closed form (batched) = "
          f"{t_fe_points / t_batch:7.1f}")


if __name__ == "__main__":
    main()
