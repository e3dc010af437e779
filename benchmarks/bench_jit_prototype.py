"""What a compiled per-frequency loop would give for small calls (issue #13): a measured prototype, not a code path.

numpy costs ~0.4 µs per operation on a 20-element array and one few-position solve is ~50 such
operations, so ``BeamModel.fields`` for 20 frequencies stays at ~1.5–2.5 µs per frequency on an
idle core however the kernel is arranged. This script times the same equations as
``BeamModel._few_kernel`` written as one scalar loop over frequencies under numba, for the simplest
case it covers (m3, rigid tip, piezo drive, one position, orders 0–3), next to the numpy kernel,
and prints numba's import and compile cost, which a user pays once per process (compile: once per
machine with ``cache=True``). numba is not a dependency of nullspot; the script says so and exits
when it is missing.

Run: python benchmarks/bench_jit_prototype.py [--cache]   (--cache: numba's on-disk cache, so a second
run shows the warm start: import plus loading the compiled kernel)
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_solver import cpu_best  # noqa: E402

import nullspot as ns  # noqa: E402


def build(cache: bool = False):
    here = Path(__file__).resolve().parent
    saved = list(sys.path)  # benchmarks/coverage.py would shadow the coverage package numba imports
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != here]
    try:
        t0 = time.process_time()
        import numba

        t_import = time.process_time() - t0
    finally:
        sys.path[:] = saved

    @numba.njit(cache=cache)
    def kernel(omega, ls, g, tc, td, kre, kim, ck, ad, af, pr, out):  # pragma: no cover - timing only
        n = omega.size
        c_rows, nt = tc.shape
        d_rows, ntd = td.shape
        pw = np.empty(nt, np.complex128)
        yc = np.empty(c_rows, np.complex128)
        yd = np.empty(d_rows, np.complex128)
        m = np.empty((2, 2), np.complex128)
        r = np.empty(2, np.complex128)
        for i in range(n):
            w = omega[i]
            lam = complex(ls * w * w, -ls * g * w)
            pw[0] = 1.0
            for k in range(1, nt):
                pw[k] = pw[k - 1] * lam
            for c in range(c_rows):  # the table blocks "w" (8 rows) and "e1" (8 rows) of _FewTable
                acc = 0j
                for k in range(nt):
                    acc += tc[c, k] * pw[k]
                yc[c] = acc
            for c in range(d_rows):  # block "g" (2 × 4)
                acc = 0j
                for k in range(ntd):
                    acc += td[c, k] * pw[k]
                yd[c] = acc
            g00, g01, g10, g11 = yd[2], yd[3], yd[6], yd[7]
            inv = 1.0 / (g00 * g11 - g01 * g10)
            i00, i01, i10, i11 = g11 * inv, -g01 * inv, -g10 * inv, g00 * inv
            h00, h01 = i00 * yd[0] + i01 * yd[4], i00 * yd[1] + i01 * yd[5]
            h10, h11 = i10 * yd[0] + i11 * yd[4], i10 * yd[1] + i11 * yd[5]
            for row in range(2):
                kk = complex(kre[row], kim[row] * w)
                q0 = kk * ck[row, 0] + pr[row, 0] * h00 + pr[row, 1] * h10
                q1 = kk * ck[row, 1] + pr[row, 0] * h01 + pr[row, 1] * h11
                m[row, 0] = q0 * yc[0] + q1 * yc[2] + pr[row, 0] * yc[4] + pr[row, 1] * yc[6]
                m[row, 1] = q0 * yc[1] + q1 * yc[3] + pr[row, 0] * yc[5] + pr[row, 1] * yc[7]
                r[row] = kk * ad[row] + af[row]
            s0, s1 = max(abs(m[0, 0]), abs(m[0, 1])), max(abs(m[1, 0]), abs(m[1, 1]))
            p, q = (1, 0) if abs(m[1, 0]) * s0 > abs(m[0, 0]) * s1 else (0, 1)
            f = m[q, 0] / m[p, 0]
            b = (r[q] - f * r[p]) / (m[q, 1] - f * m[p, 1])
            a = (r[p] - m[p, 1] * b) / m[p, 0]
            for j in range(4):
                out[j, i] = yc[8 + 2 * j] * a + yc[9 + 2 * j] * b

    return kernel, t_import


def main() -> int:
    try:
        kernel, t_import = build(cache="--cache" in sys.argv[1:])
    except ImportError:
        print("numba is not installed: nothing to measure (pip install numba to run this prototype)")
        return 0
    probe, contact = ns.preset("multi75e-g"), ns.Contact(normal_stiffness=1500.0)
    bm = ns.BeamModel(probe, contact, "m3")
    amps = np.array(ns.Drive.piezo().amplitudes())[None]
    x = np.array([0.9])
    plan = bm._few_plan(x, (0, 1, 2, 3), amps)
    assert plan.kind == "rigid" and not plan.has_u and not plan.has_e
    print(f"import numba: {t_import:.2f} s CPU")
    for n in (20, 2000):
        om = 2 * np.pi * np.linspace(10e3, 700e3, n)
        s_max = (bm.lam_scale * om.max() * np.hypot(om.max(), bm.g)) ** 0.25
        tc, td = plan.table.truncated(s_max)
        k_re, k_im = (k[:, 0].copy() for k in bm._springs())
        args = (om, bm.lam_scale, bm.g, tc, td, k_re, k_im, plan.ck_rigid,
                plan.ad_rigid[:, 0].copy(), plan.af_rigid[:, 0].copy(), plan.pr)
        out = np.empty((4, n), complex)
        t0 = time.process_time()
        kernel(*args, out)
        t_first = time.process_time() - t0
        ref = bm.fields(om, x, amps)
        diff = max(float(np.max(np.abs(out[j] - ref[j][:, 0, 0]))) / float(np.max(np.abs(ref[j]))) for j in range(4))

        def call(n=n, args=args):
            kernel(*args, np.empty((4, n), complex))

        t_jit = cpu_best(call, repeat=5) / n
        t_np = cpu_best(lambda om=om: bm.fields(om, x, amps), repeat=5) / n
        print(f"{n:5d} frequencies: numba loop {t_jit * 1e6:6.3f} µs per frequency ({t_jit * n * 1e6:7.1f} µs a call), "
              f"numpy kernel {t_np * 1e6:6.3f} µs ({t_np / t_jit:4.1f}×); max difference {diff:.1e} of the field; "
              f"first call {t_first:.2f} s CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
