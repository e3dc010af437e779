"""Benchmark of the 3-D FE model: time and memory per k* at two mesh densities, and the f_CR change.

Each run is one k*: mesh + field (once per mesh level) and, per k*, assembly + modes + Ritz model +
resonance + quasistatic solve. Ratios are against the baseline (coarse mesh, first k*) measured in
the same process. Peak memory is the process's resident-set high-water mark (it only grows).

    python benchmarks/bench_fem3d.py [--levels coarse,default] [--kstars 1e3,1e4,1e5,1e6]
"""

from __future__ import annotations

import argparse
import resource
import time


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="coarse,default")
    ap.add_argument("--kstars", default="1e3,1e4,1e5,1e6")
    args = ap.parse_args(argv)
    try:
        import ngsolve  # noqa: F401
    except ImportError:
        print("skipped: install the fem3d extra: pip install 'nullspot[fem3d]'")
        return 0
    import nullspot as ns
    from nullspot.fem3d import FEMModel

    probe = ns.preset("multi75e-g")
    levels = [s.strip() for s in args.levels.split(",")]
    ks = [float(k) for k in args.kstars.split(",")]
    rows = {}
    base = None
    print(f"{'mesh':8s} {'k* N/m':>9s} {'tets':>6s} {'u DOFs':>7s} {'φ DOFs':>7s} {'setup s':>8s} {'k* s':>7s} "
          f"{'peak MB':>8s} {'f_CR kHz':>10s} {'t/base':>7s} {'mem/base':>8s}")
    for lvl in levels:
        t0 = time.perf_counter()
        model = FEMModel(probe, mesh=lvl)
        setup = time.perf_counter() - t0
        for k in ks:
            t1 = time.perf_counter()
            o = model.contact(k).operating_points()
            dt = time.perf_counter() - t1
            mem = rss_mb()
            if base is None:
                base = (dt + setup, mem)
            rows[(lvl, k)] = o.resonance.frequency
            print(f"{lvl:8s} {k:9.0e} {model.m3d.n_elements:6d} {o.info['n_dofs']:7d} {model.field.n_dofs:7d} "
                  f"{setup:8.2f} {dt:7.2f} {mem:8.0f} {o.resonance.frequency / 1e3:10.3f} "
                  f"{(dt + setup) / base[0]:7.2f} {mem / base[1]:8.2f}")
    for a, b in zip(levels, levels[1:]):
        print(f"\nf_CR change {a} -> {b} (relative):")
        for k in ks:
            print(f"  k* = {k:8.0e} N/m: {rows[(b, k)] / rows[(a, k)] - 1:+.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
