"""fit-sweep on a 30 × 992 spectrogram of the realistic virtual sweep (issue #10 goal: ≤ 2 s CPU on one
core; a peer's calibrated Euler–Bernoulli fit of one dense grid takes 97–183 s).

Prints the CPU time (``time.process_time``, best of ``--rounds``) of the current fit and of the
pre-#10-speed-work fit frozen in ``benchmarks/_frozen_fit.py``, run back to back in this process on
the same spectrogram (imports warmed first), their ratio, χ²ᵣ and the main fitted values of both.
The frozen fit runs on today's solver and spot (a continuous cut at the free end), so the ratio is
the fit's own gain. Not asserted anywhere.

Run: ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/bench_fit.py [--drift-off] [--no-old]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # for _frozen_fit


def _run(fit_sweep, spec, probe, rounds):
    """(fit, best CPU s, its wall s) over ``rounds`` runs: contention only ever adds time."""
    best = (None, float("inf"), float("inf"))
    for _ in range(rounds):
        t0, w0 = time.process_time(), time.perf_counter()
        fit = fit_sweep(spec, probe)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        if cpu < best[1]:
            best = (fit, cpu, wall)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drift-off", action="store_true", help="no stiffness drift (one k* for the sweep)")
    ap.add_argument("--no-old", action="store_true", help="skip the frozen previous fit")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=3, help="runs of each fit; the best CPU time is printed")
    a = ap.parse_args()
    import scipy.optimize  # noqa: F401  (warm the imports both fits make on first use)

    import nullspot.experiment.branches  # noqa: F401
    import nullspot.nulls  # noqa: F401
    from nullspot.instrument.fit import fit_sweep
    from nullspot.instrument.virtual import VirtualInstrument, realistic_config
    from nullspot.probe import preset

    changes = {"seed": a.seed, **({"stiffness_drift_per_um": 0.0} if a.drift_off else {})}
    spec = VirtualInstrument(realistic_config(**changes)).sweep_spectrogram(1000.0, np.arange(30.0) * 0.95)
    probe = preset("multi75e-g")
    label = f"fit-sweep 30 x {spec.sizes['frequency']} ({'one k*' if a.drift_off else 'per-tune k*'})"
    runs = {"new": _run(fit_sweep, spec, probe, a.rounds)}
    if not a.no_old:
        import _frozen_fit

        runs["old"] = _run(_frozen_fit.fit_sweep, spec, probe, a.rounds)
    for key, (fit, cpu, wall) in runs.items():
        d = fit.to_dict()
        print(f"{label} [{key}]: CPU {cpu:.2f} s, wall {wall:.2f} s; chi2_r = {d['chi2_reduced']:.4f}; ok = {d['ok']}; "
              f"k* = {d['k_star_n_per_m']:.2f} N/m, f_free = {d['f_free_hz']:.1f} Hz, origin = "
              f"{d['origin_from_end_um']:.4f} um, D-NS = {d['d_ns_um']:.4f} um")
    cpu = runs["new"][1]
    print(f"ratio to the 2 s goal: {cpu / 2.0:.2f}; speed-up over the 97-183 s baseline: {97 / cpu:.0f}-{183 / cpu:.0f}x")
    if "old" in runs:
        print(f"speed-up over the previous fit (same process): {runs['old'][1] / cpu:.2f}x")


if __name__ == "__main__":
    main()
