"""fit-sweep on a 30 × 992 spectrogram of the realistic virtual sweep (issue #10 goal: ≤ 2 s on one
core; a peer's calibrated Euler–Bernoulli fit of one dense grid takes 97–183 s).

Prints the CPU time of the fit (one process; set OMP/OPENBLAS threads to 1 for one core), its χ²ᵣ
and the ratio to the goal and to the peer's baseline. Not asserted anywhere.

Run: ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_fit.py [--drift-off]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drift-off", action="store_true", help="no stiffness drift (one k* for the sweep)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    from nullspot.instrument.fit import fit_sweep
    from nullspot.instrument.virtual import VirtualInstrument, realistic_config
    from nullspot.probe import preset

    changes = {"seed": a.seed, **({"stiffness_drift_per_um": 0.0} if a.drift_off else {})}
    spec = VirtualInstrument(realistic_config(**changes)).sweep_spectrogram(1000.0, np.arange(30.0) * 0.95)
    t0, w0 = time.process_time(), time.perf_counter()
    fit = fit_sweep(spec, preset("multi75e-g"))
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    print(f"fit-sweep 30 x {spec.sizes['frequency']} ({'one k*' if a.drift_off else 'per-tune k*'}): "
          f"CPU {cpu:.2f} s, wall {wall:.2f} s; chi2_r = {fit.chi2_reduced:.3f}; ok = {fit.ok}")
    print(f"ratio to the 2 s goal: {cpu / 2.0:.2f}; speed-up over the 97-183 s baseline: {97 / cpu:.0f}-{183 / cpu:.0f}x")


if __name__ == "__main__":
    main()
