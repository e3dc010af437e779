"""Coverage study: do the package's nominal-95 % intervals contain the virtual instrument's truth?

``python benchmarks/coverage.py [--n N] [--json] [--jobs J] [--cases SUBSTRING,...] [--step-um S]``

For every case, N seeded virtual runs (default 200). A case is one interval the package reports
× detection (displacement, slope) × load (250, 1000, 1750 nN) × noise level (the instrument's
default noise floor and 4× it):

* ``d_ns``        — analyze-sweep's D-NS (S-NS with slope detection), truth ``truth.json``'s
  ``ns_um``: the modal zero (:meth:`VirtualInstrument.modal_null_um`, the minimum of the
  residue's |R|; the minimum of |z| at f_CR, ``ns_tune_min_um``, includes the background and is
  4.6 nm off at 250 nN);
* ``f_cr``        — analyze-load's contact resonance, ``sweep_mean`` ± 1.96 se (one oscillator fitted
  jointly to every tune, :func:`nullspot.dho.fit_shared_oscillator`), truth the modulus |f*| of the
  model's complex eigenfrequency (the pole, what the oscillator's f0 measures; ``truth.json``'s
  ``f_cr_hz`` is the amplitude peak of |z(L/2)|, 0.7–5.4 Hz lower at 1750–250 nN);
* ``d_esbs_trace``, ``d_esbs_retrace``, ``d_esbs_average`` — analyze-contrast's D-ESBS with the free
  end given (``--free-end-um``), truth ``esbs_um`` (cases whose truth lies beyond the free end are
  listed as such, not scored); ``--step-um 2`` runs the sweeps and images at 2 µm steps over the
  same span (case names end in ``/step2um``; no adaptive or fit-sweep cases);
* ``adaptive``    — the adaptive acquisition's D-NS (each run is a whole adaptive search; ``--adaptive-n``
  sets their number, default N);
* the fit engineer's cases from ``benchmarks/coverage_fit.py`` (``CASES``) when present.

The analysis inputs are simulated directly: a :class:`VirtualInstrument` whose noiseless detected
response is computed once per detection × load and reused by every seed (the noise, the tune and
image layouts are the instrument's own), stacked in memory as the readers would return them, then
the package's analysis functions. Each worker uses one BLAS thread (:func:`nullspot.parallel.limit_blas_threads`).
Printed per case: coverage (fraction of intervals containing the
truth), its binomial standard error, the mean bias (estimate − truth), the mean half-width and the
spread (standard deviation) of the estimates — a half-width far above 1.96 × spread + |bias| is an
inflated interval even when its coverage looks fine.
``--json`` prints ``{case: {"coverage": c, "bias": b, "n": n}}``. Goal: 0.90–0.99 for every case.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

# one BLAS thread per process: the study runs one worker per core, and OpenBLAS's threads on the
# small complex products of the oscillator fits cost ~4× the CPU time (measured: 1.0 → 0.22 s per sweep)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from functools import partial

import numpy as np

from nullspot.defaults import DETECTIONS
from nullspot.parallel import limit_blas_threads

LOADS_NN = (250.0, 1000.0, 1750.0)
NOISE_FACTORS = {"noise1x": 1.0, "noise4x": 4.0}
LEVEL_Z = 1.959963984540054  # two-sided 95 % normal quantile

_DETECTED: dict = {}  # (detection, k*, frequencies, x) → noiseless detected response per channel


def _instrument(detection: str, noise: str, seed: int):
    """A virtual instrument whose noiseless response is cached across seeds (same physics)."""
    from nullspot.instrument.virtual import VirtualConfig, VirtualInstrument

    class CachedVirtual(VirtualInstrument):
        prefetch_x: np.ndarray | None = None

        def detected(self, contact, frequencies, x_centres):
            f = np.atleast_1d(np.asarray(frequencies, float))
            x = np.atleast_1d(np.asarray(x_centres, float))
            key = (self.config.detection, contact.normal_stiffness, f.tobytes())
            cols = _DETECTED.setdefault(key, {})
            missing = [v for v in x if v not in cols]
            if missing:
                todo = np.union1d(missing, self.prefetch_x if self.prefetch_x is not None else [])
                d = super().detected(contact, f, todo)
                for j, v in enumerate(todo):
                    cols[float(v)] = {k: arr[:, j] for k, arr in d.items()}
            return {k: np.stack([cols[float(v)][k] for v in x], axis=1) for k in cols[float(x[0])]}

    base = VirtualConfig(detection=detection)
    cfg = replace(base, noise_pm_per_rthz=base.noise_pm_per_rthz * NOISE_FACTORS[noise], seed=seed)
    return CachedVirtual(cfg)


_TRUTH: dict = {}


def _truth(detection: str, load: float, positions) -> dict:
    key = (detection, load)
    if key not in _TRUTH:
        from nullspot.resonance import resonances
        from nullspot.solver import BeamModel

        inst = _instrument(detection, "noise1x", 0)
        t = inst.truth(load, (min(positions), max(positions)))
        c = inst.config
        res = resonances(BeamModel(c.probe, inst.contact(load, drift=False), c.model))[0]
        t["f_natural_hz"] = abs(res.complex_frequency)
        t["free_end_um"] = inst.position_of(c.probe.length)
        _TRUTH[key] = t
    return _TRUTH[key]


_POSITIONS: dict = {}


def _positions(detection: str, load: float, step_um: float = 1.0) -> np.ndarray:
    """The positions ``acquire`` would use by default for this load (model-predicted span);
    ``step_um`` ≠ 1: the same span (30 µm) at that step."""
    key = (detection, load, step_um)
    if key not in _POSITIONS:
        from nullspot.instrument.workflow import model_positions_um

        p = model_positions_um(_instrument(detection, "noise1x", 0), [load], step_um=step_um,
                               count=max(3, round(30 / step_um)))
        _POSITIONS[key] = np.asarray(p if p is not None else np.arange(0.0, 30.5, 1.0))
    return _POSITIONS[key]


def _tune_window(inst, load: float, first_position: float) -> tuple[float, float]:
    from nullspot.instrument.workflow import locate_resonance

    inst.set_load(load)
    inst.move_laser(first_position)
    fc = locate_resonance(inst, 150e3, 800e3)
    return max(fc - 60e3, 1.0), fc + 60e3


def _sweep_run(detection: str, load: float, noise: str, seed: int, step_um: float = 1.0) -> dict:
    """One dense laser sweep (the acquire defaults: 1000-point tunes ±60 kHz) → D-NS and f_CR."""
    import xarray as xr

    from nullspot.experiment.branches import fit_branches
    from nullspot.experiment.dns import d_ns
    from nullspot.experiment.load import sweep_mean
    from nullspot.experiment.spectrogram import spectrogram

    pos = _positions(detection, load, step_um)
    truth = _truth(detection, load, pos)
    inst = _instrument(detection, noise, seed)
    inst.prefetch_x = inst.x_of(pos)
    f_lo, f_hi = _tune_window(inst, load, pos[0])
    tunes = []
    for p in pos:
        inst.move_laser(p)
        t = inst.acquire_tune(f_lo, f_hi, 1000, None)
        tunes.append(xr.Dataset({"amplitude": ("frequency", t.amplitude_v), "phase": ("frequency", t.phase_deg)},
                                coords={"frequency": t.frequency_hz}))
    br = fit_branches(spectrogram(tunes, pos))
    out = {}
    res = d_ns(br)
    if res.position_um is not None and res.ci_um is not None:
        out["d_ns"] = (res.ci_um[0], res.ci_um[1], truth["ns_um"], res.position_um)
    else:
        out["d_ns"] = (math.nan, math.nan, truth["ns_um"], math.nan)
    f, se = sweep_mean(br, "resonance_hz")
    out["f_cr"] = (f - LEVEL_Z * se, f + LEVEL_Z * se, truth["f_natural_hz"], f)
    return out


def _contrast_run(detection: str, load: float, noise: str, seed: int, step_um: float = 1.0) -> dict:
    """PFM images (the acquire defaults: 16 × 128, 10 µm) at every position → D-ESBS, the free end
    given (``analyze-contrast --free-end-um``: the lever's geometry is known)."""
    import xarray as xr

    from nullspot.experiment.contrast import contrast_table
    from nullspot.experiment.desbs import d_esbs

    pos = _positions(detection, load, step_um)
    truth = _truth(detection, load, pos)
    inst = _instrument(detection, noise, seed)
    inst.prefetch_x = inst.x_of(pos)
    inst.set_load(load)
    images = []
    for p in pos:
        inst.move_laser(p)
        im = inst.acquire_image(10e-6, 16, 128)
        images.append(xr.Dataset({k: (("y", "x"), v) for k, v in im.layers.items()}))
    res = d_esbs(contrast_table(images, pos), free_end_um=truth["free_end_um"])  # as --free-end-um
    out = {}
    for k, zc in res.crossings.items():
        t = truth["esbs_um"].get(k)
        if t is None:
            t = math.inf  # beyond the free end: not scored
        if zc.position is None or zc.ci is None:
            out[f"d_esbs_{k}"] = (math.nan, math.nan, t, math.nan)
        else:
            out[f"d_esbs_{k}"] = (zc.ci[0], zc.ci[1], t, zc.position)
    return out


def _adaptive_run(detection: str, load: float, noise: str, seed: int) -> dict:
    """One adaptive D-NS search over the default span (tol 0.05 µm, ≤ 30 positions)."""
    from nullspot.instrument.adaptive import adaptive_d_ns

    pos = _positions(detection, load)
    truth = _truth(detection, load, pos)
    inst = _instrument(detection, noise, seed)
    r = adaptive_d_ns(inst, load, (float(pos.min()), float(pos.max())), tol_um=0.05, max_points=len(pos))
    ci = r["d_ns_ci_um"]
    if ci is None:
        return {"adaptive": (math.nan, math.nan, truth["ns_um"], math.nan)}
    return {"adaptive": (ci[0], ci[1], truth["ns_um"], r["d_ns_um"])}


RUNS = {"sweep": _sweep_run, "contrast": _contrast_run, "adaptive": _adaptive_run}


def _task(args) -> list[tuple[str, tuple]]:
    kind, detection, load, noise, seeds, step_um = args
    step = {} if step_um == 1.0 else {"step_um": step_um}  # the adaptive run chooses its own positions
    tag = "" if step_um == 1.0 else f"/step{step_um:g}um"
    out = []
    for s in seeds:
        for q, v in RUNS[kind](detection, load, noise, s, **step).items():
            out.append((f"{q}/{detection}/{load:g}nN/{noise}{tag}", v))
    return out


def _fit_task(args) -> list[tuple[str, tuple]]:
    names, seeds = args
    from coverage_fit import CASES  # noqa: PLC0415 (benchmarks/ is on sys.path when run as a script)

    out = []
    for s in seeds:  # every case of one seed in turn: they share the seed's one fit (cached)
        for name in names:
            lo, hi, truth = CASES[name](s)
            out.append((f"fit/{name}", (lo, hi, truth, 0.5 * (lo + hi))))
    return out


def _fit_cases() -> list[str]:
    try:
        from coverage_fit import CASES
    except ImportError:
        return []
    return list(CASES)


def summarise(rows: dict[str, list[tuple]]) -> dict[str, dict]:
    """Per case: coverage, bias (mean estimate − truth), mean half-width, spread (standard deviation
    of the estimates), n (scored runs), failures."""
    out = {}
    for case, vals in sorted(rows.items()):
        a = np.array(vals, float).reshape(-1, 4)
        lo, hi, truth, est = a.T
        if np.all(~np.isfinite(truth)):
            out[case] = {"coverage": None, "bias": None, "n": 0, "failed": 0,
                         "note": "truth beyond the free end: not scored"}
            continue
        ok = np.isfinite(lo) & np.isfinite(hi)
        cov = float(np.mean(ok & (lo <= truth) & (truth <= hi)))  # a failed analysis counts as a miss
        bias = float(np.mean(est[ok] - truth[ok])) if ok.any() else None
        out[case] = {"coverage": cov, "bias": bias, "n": int(a.shape[0]), "failed": int((~ok).sum()),
                     "half_width": float(np.mean(0.5 * (hi[ok] - lo[ok]))) if ok.any() else None,
                     "spread": float(np.std(est[ok], ddof=1)) if ok.sum() > 1 else None}
    return out


def run(n: int = 200, *, jobs: int = 2, select: list[str] | None = None, adaptive_n: int | None = None,
        kinds=("sweep", "contrast", "adaptive"), loads=LOADS_NN, detections=DETECTIONS,
        noises=tuple(NOISE_FACTORS), fit_cases: bool = True, step_um: float = 1.0) -> dict[str, dict]:
    """Run the study; returns :func:`summarise` of every case (``select``: case-name substrings;
    ``step_um``: the position step of the sweeps and images, 1 µm as ``acquire``'s default)."""
    adaptive_n = n if adaptive_n is None else adaptive_n
    tasks = []
    chunk = max(1, math.ceil(n / 4))  # fit cases: split so both workers share them
    for kind in kinds:
        m = adaptive_n if kind == "adaptive" else n
        for det in detections:
            for load in loads:
                for noise in noises:
                    if kind == "adaptive" and noise != "noise1x":
                        continue
                    names = ([f"d_ns/{det}/{load:g}nN/{noise}"] if kind != "contrast" else
                             [f"d_esbs_{k}/{det}/{load:g}nN/{noise}" for k in ("trace", "retrace", "average")])
                    if kind == "sweep":  # a sweep run scores the f_CR too (--cases f_cr selects it)
                        names.append(f"f_cr/{det}/{load:g}nN/{noise}")
                    if select and not any(s in nm for s in select for nm in names + [kind]):
                        continue
                    # one task per configuration: its noiseless response is computed once per process
                    if kind == "adaptive" and step_um != 1.0:
                        continue
                    tasks.append((_task, (kind, det, load, noise, list(range(m)), step_um)))
    if fit_cases:
        names = [nm for nm in _fit_cases() if not select or any(s in f"fit/{nm}" for s in select)]
        if names:
            for i in range(0, n, chunk):
                tasks.append((_fit_task, (names, list(range(i, min(i + chunk, n))))))
    rows: dict[str, list] = {}
    if jobs > 1:
        with ProcessPoolExecutor(jobs, initializer=partial(limit_blas_threads, 1)) as ex:
            futs = [ex.submit(fn, a) for fn, a in tasks]
            results = [f.result() for f in futs]
    else:
        results = [fn(a) for fn, a in tasks]
    for res in results:
        for case, v in res:
            rows.setdefault(case, []).append(v)
    return summarise(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="seeded runs per case (default 200)")
    ap.add_argument("--json", action="store_true", help='print {case: {"coverage", "bias", "n"}}')
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--cases", default="", help="comma-separated substrings selecting cases (e.g. d_ns,f_cr)")
    ap.add_argument("--adaptive-n", type=int, default=None, help="runs per adaptive case (default n)")
    ap.add_argument("--step-um", type=float, default=1.0, help="position step of sweeps and images (default 1)")
    a = ap.parse_args(argv)
    if a.n < 1:
        print("error: --n must be ≥ 1", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    select = [s.strip() for s in a.cases.split(",") if s.strip()] or None
    if not (0 < a.step_um <= 10):
        print("error: --step-um must be in (0, 10] µm", file=sys.stderr)
        return 2
    res = run(a.n, jobs=a.jobs, select=select, adaptive_n=a.adaptive_n, step_um=a.step_um,
              fit_cases=a.step_um == 1.0)
    if a.json:
        print(json.dumps({k: {"coverage": v["coverage"], "bias": v["bias"], "n": v["n"]} for k, v in res.items()},
                         indent=1))
        return 0
    print(f"{'case':44s} {'coverage':>9s} {'±se':>6s} {'bias':>10s} {'half-width':>10s} {'spread':>10s} {'n':>4s}")
    for case, v in res.items():
        if v["coverage"] is None:
            print(f"{case:44s} {v['note']}")
            continue
        se = math.sqrt(max(v["coverage"] * (1 - v["coverage"]), 1e-12) / max(v["n"], 1))
        flag = "" if 0.90 <= v["coverage"] <= 0.99 else "  <-- outside 0.90–0.99"
        bias = "—" if v["bias"] is None else f"{v['bias']:.4g}"
        hw = "—" if v["half_width"] is None else f"{v['half_width']:.4g}"
        sp = "—" if v["spread"] is None else f"{v['spread']:.4g}"
        print(f"{case:44s} {v['coverage']:9.3f} {se:6.3f} {bias:>10s} {hw:>10s} {sp:>10s} {v['n']:4d}"
              + (f" ({v['failed']} failed)" if v["failed"] else "") + flag)
    print(f"({time.perf_counter() - t0:.0f} s; units: µm for positions, Hz for f_cr)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
