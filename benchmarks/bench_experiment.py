"""Benchmark: analysis of a 30-position × 1000-point laser sweep (issue #4 target: ≤ 1 s).

Times (best of 5, same process): reading the 30 Igor-text files (baseline), and the analysis
proper (spectrogram → DHO fit of every position → antiresonances → D-NS), printed in seconds and
as a ratio to the baseline.
"""

import tempfile
import time
from pathlib import Path

from nullspot.experiment import d_ns, fit_branches, load_tunes, spectrogram
from nullspot.experiment.synthetic import synthetic_sweep


def best(fn, n=5):
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        t.append(time.perf_counter() - t0)
    return min(t), out


def main():
    with tempfile.TemporaryDirectory() as d:
        sw = synthetic_sweep(Path(d), n_freq=1000, noise=0.03)
        t_read, sf = best(lambda: load_tunes([d]))
        t_an, res = best(lambda: d_ns(fit_branches(spectrogram(sf.tunes, sf.positions_um))))
        t_all, _ = best(lambda: (lambda s: d_ns(fit_branches(spectrogram(s.tunes, s.positions_um))))(
            load_tunes([d])))
    n, m = len(sf.tunes), sf.tunes[0].sizes["frequency"]
    print(f"sweep: {n} positions x {m} points")
    print(f"read files (baseline): {t_read * 1e3:8.1f} ms")
    print(f"analysis             : {t_an * 1e3:8.1f} ms  = {t_an / t_read:5.2f} x reading")
    print(f"read + analysis      : {t_all * 1e3:8.1f} ms  (target <= 1000 ms: "
          f"{'OK' if t_all <= 1.0 else 'SLOW'})")
    print(f"D-NS {res.position_um:.3f} um (solver {sw.d_ns_um:.3f} um)")


if __name__ == "__main__":
    main()
