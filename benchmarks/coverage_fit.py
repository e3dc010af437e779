"""Coverage of fit-sweep's 95 % intervals on seeded virtual sweeps (issue #10).

``CASES: dict[str, callable]``: each ``case(seed) -> (lo, hi, truth)`` fits one seeded sweep of the
realistic virtual instrument (:func:`nullspot.instrument.virtual.realistic_config`, drift switched
off so that one k* is the truth) and returns fit-sweep's interval and the model's own value of one
operating point (stage coordinate, µm). The tunes are simulated directly (no files): what is tested
is the fit, not the file writer. ``benchmarks/coverage.py`` imports ``CASES`` when present.

Run: ``python benchmarks/coverage_fit.py [--n N] [--json]`` prints per case the fraction of
intervals containing the truth and the mean bias.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys

import numpy as np

POSITIONS_UM = np.arange(0.0, 29.0, 4.0)  # 8 tunes: a cheap sweep across the D-NS


def simulated_spectrogram(seed: int, load_nn: float = 1000.0, positions_um=POSITIONS_UM, **changes):
    """(spectrogram, virtual instrument) of one seeded realistic sweep without drift."""
    from nullspot.instrument.virtual import VirtualInstrument, realistic_config

    vi = VirtualInstrument(realistic_config(**{"stiffness_drift_per_um": 0.0, "seed": seed, **changes}))
    return vi.sweep_spectrogram(load_nn, positions_um), vi


def truth_points(vi, load_nn: float) -> dict[str, float]:
    """The model's own D-NS, S-NS, D-ESBS, S-ESBS (stage coordinate) of the virtual instrument."""
    from nullspot.nulls import operating_points

    c = vi.config
    ops = operating_points(c.probe, vi.contact(load_nn, drift=False), c.model, quasistatic_hz=30e3)
    out = {}
    for name in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
        pt = getattr(ops, name)
        out[name] = vi.position_of(pt.x_over_l * c.probe.length) if pt.kind == "interior" else math.nan
    return out


@functools.lru_cache(maxsize=8)
def _fit(seed: int, load_nn: float):
    from nullspot.instrument.fit import fit_sweep
    from nullspot.probe import preset

    spec, vi = simulated_spectrogram(seed, load_nn)
    fit = fit_sweep(spec, preset("multi75e-g"))
    return fit.to_dict(), truth_points(vi, load_nn)


def _case(point: str, load_nn: float):
    def run(seed: int):
        d, truth = _fit(int(seed), float(load_nn))
        ci = d[f"{point}_ci_um"]
        lo, hi = (ci if ci is not None else (math.nan, math.nan))
        return float(lo), float(hi), float(truth[point])
    run.__name__ = f"fit_{point}_{int(load_nn)}nN"
    return run


CASES = {f"fit-sweep {p} {int(load)} nN": _case(p, load) for load in (1000.0,) for p in ("d_ns", "s_ns", "s_esbs")}


def coverage(n: int, cases=None) -> dict[str, dict]:
    out = {}
    for name, case in (cases or CASES).items():
        hits, bias, used = 0, [], 0
        for seed in range(n):
            lo, hi, truth = case(seed)
            if not (math.isfinite(lo) and math.isfinite(hi) and math.isfinite(truth)):
                continue
            used += 1
            hits += lo <= truth <= hi
            bias.append(0.5 * (lo + hi) - truth)
        out[name] = {"coverage": hits / used if used else math.nan, "bias": float(np.mean(bias)) if bias else math.nan,
                     "n": used}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    res = coverage(a.n)
    if a.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:28s} coverage {v['coverage']:.3f}  bias {v['bias']:+.4f} µm  n={v['n']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
