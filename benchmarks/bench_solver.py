"""Solver benchmark (issues #2, #13): each figure with its ratio against the pre-#13 solver run in this process.

The previous implementation is frozen in benchmarks/_frozen_solver.py (series basis at every
frequency, 4×4 LAPACK solve per frequency); it is driven through the same public code paths
(``BeamModel.fields``, ``operating_points_batch``), so a ratio compares solvers, not callers.

- per frequency at one position: ``BeamModel.fields`` at one x for 2000 and for 20 frequencies,
  models m1–m4, piezo and electrostatic drive; and a batch of 100 contacts × 20 frequencies
  (cost per contact·frequency); with the cost of one complex multiply on this machine now, as a
  yardstick of how loaded it is;
- field map: Multi75E-G, m3, piezo + electrostatic drive, 600 positions × 2000 frequencies, peak
  memory (tracemalloc), and the peak of a 20 000 × 600 map;
- operating points: f_CR + D-NS, S-NS, D-ESBS, S-ESBS per stiffness, batched over 200 k* and
  one at a time (the single call against the pre-#13 caller, benchmarks/_frozen_single.py, on the
  frozen solver, and that caller on today's solver);
- the test suite's independent Hermite FE beam (tests/reference) for the map and the four minima.

Times are CPU seconds of this process (time.process_time, best of several runs): the machine is
shared, and wall time would measure the neighbours. Single-threaded BLAS is forced.

Run: python benchmarks/bench_solver.py [--quick]   (--quick skips the FE baseline and the 20 000 map)
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # for tests.reference
sys.path.insert(0, str(HERE))  # for _frozen_solver

import _frozen_single as frozen_single  # noqa: E402
import _frozen_solver as frozen  # noqa: E402

import nullspot as ns  # noqa: E402
import nullspot.solver as current  # noqa: E402


class _FrozenModel(frozen.BeamModel):
    """The frozen solver with the two keywords today's callers pass (``damped=False``: the undamped
    system; a boolean array: per entry), answered the frozen way, through :meth:`undamped`; driven
    as a batch only (the one-contact grid path, ``grid_fields``, is today's)."""

    _one_contact = False

    def determinant(self, omega, analytic=False, damped=True):
        if not isinstance(damped, bool):  # per entry: both systems, each where asked for
            return np.where(damped, super().determinant(omega, analytic), self.undamped().determinant(omega, analytic))
        return (super() if damped else self.undamped()).determinant(omega, analytic)

    def max_frequency(self, damped=True):
        return (super() if damped else self.undamped()).max_frequency()


class _Frozen:
    """The frozen module with :class:`_FrozenModel` as its BeamModel."""

    BeamModel = _FrozenModel


def cpu_best(fn, repeat=5, min_time=0.05):
    """Best CPU time of one call over ``repeat`` rounds (each round loops until ``min_time``)."""
    best = math.inf
    for _ in range(repeat):
        n, t0 = 0, time.process_time()
        while True:
            fn()
            n += 1
            t = time.process_time() - t0
            if t >= min_time:
                break
        best = min(best, t / n)
    return best


def yardstick(n: int) -> float:
    """CPU time of one complex multiply of ``n`` elements, 100 per timed call: the timer itself
    (``time.process_time``, ~1.2 µs a call here) would otherwise dominate a 20-element multiply."""
    a = np.linspace(1.0, 2.0, n) * (1 + 1j)

    def hundred():
        for _ in range(100):
            a * a

    return cpu_best(hundred, repeat=5) / 100


def peak_mib(fn):
    tracemalloc.start()
    out = fn()
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    del out
    return peak


def line(label, new, old=None, unit="µs", scale=1e6, extra="", target=None):
    ratio = f"   {old / new:5.1f}× faster than pre-#13 ({old * scale:8.2f} {unit})" if old is not None else ""
    if target is not None:
        extra += f"   target ≤ {target:g} {unit}: {'met' if new * scale <= target else 'NOT met'}"
    print(f"  {label:<46s}: {new * scale:8.2f} {unit}{ratio}{extra}")


def main(quick: bool = False) -> None:
    probe = ns.preset("multi75e-g")
    contact = ns.Contact(normal_stiffness=1500.0)
    drives = {"piezo": ns.Drive.piezo(), "electrostatic": ns.Drive.body_electrostatic(3.0, 1.0)}
    print(f"nullspot solver benchmark (one core, CPU time) — {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}")

    t_mul = {n: yardstick(n) for n in (20, 2000)}
    print(f"(machine now: one complex multiply of 2000 / 20 elements takes {t_mul[2000] * 1e6:.2f} / "
          f"{t_mul[20] * 1e6:.2f} µs; 1.8 / 0.48 µs on a quiet machine, 2026-12-18)")
    print("per frequency at one position (x = 0.9 L), BeamModel.fields:")
    for n in (2000, 20):
        om = 2 * np.pi * np.linspace(10e3, 700e3, n)
        for model in ("m1", "m2", "m3", "m4"):
            for dname, drive in drives.items():
                amps = np.array(drive.amplitudes(), float)[None]
                t = {}
                for key, mod in (("new", current), ("old", frozen)):
                    bm = mod.BeamModel(probe, contact, model)
                    t[key] = cpu_best(lambda bm=bm: bm.fields(om, np.array([0.9]), amps), repeat=3) / n
                line(f"{n:5d} frequencies, {model}, {dname}", t["new"], t["old"], target=0.3 if n > 20 else 1.0,
                     extra=f"   ({t['new'] * n * 1e6:.0f} µs a call)" if n <= 20 else "")
    ks = np.geomspace(1e2, 1e6, 100)
    om = 2 * np.pi * np.linspace(10e3, 700e3, 20)
    for model in ("m1", "m4"):
        for dname, drive in drives.items():
            amps = np.array(drive.amplitudes(), float)[None]
            t = {}
            for key, mod in (("new", current), ("old", frozen)):
                bm = mod.BeamModel(probe, ns.Contact.isotropic(1e4), model, normal_stiffness=ks, lateral_stiffness=ks)
                t[key] = cpu_best(lambda bm=bm: bm.fields(om[None, :], np.array([0.9]), amps), repeat=3) / (ks.size * om.size)
            line(f"100 k* × 20 frequencies, {model}, {dname}", t["new"], t["old"], extra="  per k*·frequency",
                 target=1.0)

    print("field map (m3, piezo + electrostatic, z and z′):")
    drive = ns.Drive.piezo() + ns.Drive.body_electrostatic(3.0, 1.0)
    amps = np.array(drive.amplitudes(), float)[None]
    x = np.linspace(0, 1, 600)
    om = 2 * np.pi * np.linspace(10e3, 700e3, 2000)
    t, peak = {}, {}
    for key, mod in (("new", current), ("old", frozen)):
        bm = mod.BeamModel(probe, contact, "m3")
        t[key] = cpu_best(lambda bm=bm: bm.fields(om, x, amps, (0, 1)), repeat=3)
        peak[key] = peak_mib(lambda bm=bm: bm.fields(om, x, amps, (0, 1)))
    line("600 × 2000 (target ≤ 50 ms, ≤ 80 MiB)", t["new"], t["old"], "ms", 1e3,
         f"   peak {peak['new']:.0f} MiB (pre-#13 {peak['old']:.0f} MiB)")
    t_solve = cpu_best(lambda: ns.solve(probe, contact, drive, om / (2 * np.pi), x * probe.length, "m3",
                                        orders=(0, 1)), repeat=3)
    line("ns.solve, same map (Dataset included)", t_solve, None, "ms", 1e3)
    if not quick:
        om20 = 2 * np.pi * np.linspace(10e3, 700e3, 20000)
        bm = current.BeamModel(probe, contact, "m3")
        p20 = peak_mib(lambda: bm.fields(om20, x, amps, (0, 1)))
        bm_old = frozen.BeamModel(probe, contact, "m3")
        p20_old = peak_mib(lambda: bm_old.fields(om20, x, amps, (0, 1)))
        print(f"  {'20 000 × 600 peak memory (output 366 MiB)':<46s}: {p20:8.0f} MiB   pre-#13 {p20_old:.0f} MiB"
              f"   (target ≤ 10 × the 600 × 2000 peak)")

    print("operating points (f_CR + D-NS, S-NS, D-ESBS, S-ESBS), m4:")
    ks = np.geomspace(1e2, 1e6, 200)
    t = {}
    for key, mod in (("new", current), ("old", _Frozen)):
        bm = mod.BeamModel(probe, ns.Contact.isotropic(1e4), "m4", normal_stiffness=ks, lateral_stiffness=ks)
        t[key] = cpu_best(lambda bm=bm: ns.operating_points_batch(bm), repeat=2, min_time=0) / ks.size
    line("batched over 200 k*, per stiffness", t["new"], t["old"], "ms", 1e3)
    t_batch = t["new"]
    few = ks[::20]
    t = {}
    # pre-#13 single call: its own caller (frozen_single: bracketing, secant, peak zoom, four
    # separate Newton refinements) on the frozen solver; and that caller on today's solver
    t["new"] = cpu_best(lambda: [ns.operating_points(probe, ns.Contact.isotropic(k), "m4") for k in few],
                        repeat=3, min_time=0) / few.size
    t["old"] = cpu_best(lambda: [frozen_single.operating_points_batch(frozen.BeamModel(probe, ns.Contact.isotropic(k),
                                                                                       "m4")) for k in few],
                        repeat=3, min_time=0) / few.size
    t["old_caller"] = cpu_best(lambda: [frozen_single.operating_points_batch(current.BeamModel(
        probe, ns.Contact.isotropic(k), "m4")) for k in few], repeat=3, min_time=0) / few.size
    line("one stiffness per call (target ≤ 2 ms)", t["new"], t["old"], "ms", 1e3)
    # a design study (Fig. S11): every call on a new geometry, so every per-geometry table is built;
    # the frozen solver memoises nothing, so its figure above is its first-call cost too
    fresh = iter(range(1, 10**6))

    def new_geometry():
        for k in few:
            p = probe.replace(tip_height=probe.tip_height * (1 + 1e-4 * next(fresh)))
            ns.operating_points(p, ns.Contact.isotropic(k), "m4")

    t_geo = cpu_best(new_geometry, repeat=3, min_time=0) / few.size
    line("one stiffness per call, a new geometry each", t_geo, t["old"], "ms", 1e3)
    label = "pre-#13 caller on today's solver"
    print(f"  {label:<46s}: {t['old_caller'] * 1e3:8.2f} ms   {t['old_caller'] / t['new']:5.1f}× slower than today's caller")

    if quick:
        return
    # baselines: the test suite's independent Hermite FE (64 elements + Richardson)
    from tests.reference.beam_spec import BeamSpec
    from tests.reference.hermite_fe import fe_min_position, fe_solve

    spec = BeamSpec(L=probe.length, EI=probe.flexural_rigidity, m=probe.lever_mass, g=probe.air_damping,
                    delta_x=probe.tip_setback, H=probe.tip_height, phi=probe.tilt, k1=1500.0, c1=20e-6,
                    d1=3e-12, w=probe.width, vac_dv=3.0)
    f = om / (2 * np.pi)
    xs = x * probe.length
    f_sub = f[::100]  # 20 frequencies, scaled up to 2000
    t0 = time.process_time()
    for ff in f_sub:
        fe_solve(spec, 2 * math.pi * ff).eval(xs)
    t_fe_map = (time.process_time() - t0) * f.size / f_sub.size
    bm = current.BeamModel(probe, contact, "m3")
    t_map = cpu_best(lambda: bm.fields(om, x, amps, (0, 1)), repeat=3)
    print("independent Hermite FE (tests/reference):")
    print(f"  {'same map, extrapolated from 20 frequencies':<46s}: {t_fe_map * 1e3:8.1f} ms   "
          f"FE / closed form = {t_fe_map / t_map:7.1f}")
    ops = ns.operating_points(probe, contact, "m3")
    w_cr, w_q = 2 * math.pi * ops.resonance.frequency, 2 * math.pi * 30e3
    L = probe.length

    def fe_points():  # the four minima by FE (resonance frequency taken as given)
        fe_min_position(spec, w_cr, (0.8 * L, L), "z")
        fe_min_position(spec, w_cr, (0.05 * L, 0.9 * L), "dz")
        fe_min_position(spec.replace(d1=0.0), w_q, (0.8 * L, L), "z")
        fe_min_position(spec.replace(d1=0.0), w_q, (0.05 * L, 0.9 * L), "dz")

    t0 = time.process_time()
    fe_points()
    t_fe_points = time.process_time() - t0
    print(f"  {'4 minima only':<46s}: {t_fe_points * 1e3:8.2f} ms   FE / closed form (batched) = "
          f"{t_fe_points / t_batch:7.1f}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv[1:])
