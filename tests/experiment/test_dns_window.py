"""The D-NS local fit does not straddle the tip's kink (issue #10: analyze-sweep's D-NS was biased by
−2…−3 nm, 3–5 spreads, and its interval was ~10× the spread at the default noise).

The contact force acts at the tip, set back from the free end; the displacement null lies 2–4 µm
beyond it, in the overhang, where the lever is free of load and its mode shape is straight, while
on the clamp side it still curves: the curvature jumps at the tip (the tip's moment), and the
Gaussian spot (σ = 1 µm, 1/e² diameter 4 µm) smooths that jump over ~±2 µm. A closed-form stand-in:
R(x) = g(x) + iB with g = spot average of (x − x_n) + κ·min(x − x_t, 0)², its zero found by brentq
(independent of d_ns). κ = 0.005 /µm and σ = 8e-4 give what the virtual instrument shows at the
default noise: a 10-position quadratic misses the zero by 1.9 nm with χ²ᵣ ≈ 20.
"""

import numpy as np
from scipy.optimize import brentq

from nullspot.experiment.dns import d_ns

from .test_dns_axis import _branches

X_N, X_TIP, KAPPA, B, SIGMA = 26.7, 24.1, 0.005, 0.02, 8e-4
_U = np.linspace(-4.0, 4.0, 801)
_W = np.exp(-0.5 * _U**2) / np.exp(-0.5 * _U**2).sum()


def _g(x: float) -> float:
    xs = x + _U  # spot σ = 1 µm
    return float(np.sum(_W * ((xs - X_N) + KAPPA * np.minimum(xs - X_TIP, 0.0) ** 2)))


def test_zero_near_the_tip_kink_is_unbiased_and_its_interval_honest():
    x0 = brentq(_g, 20.0, 30.0, xtol=1e-12)
    pos = np.arange(5.0, 35.0)  # the acquire default: 30 positions 1 µm apart
    R0 = np.array([_g(p) for p in pos]) + 1j * B
    # noiseless: the fixed 10-position window was 1.86 nm off; 0.5 nm is below the spread (0.6 nm)
    assert abs(d_ns(_branches(pos, R0, SIGMA)).position_um - x0) < 5e-4
    rng = np.random.default_rng(1)
    est, half, inside = [], [], 0
    n = 200
    for _ in range(n):
        R = R0 + SIGMA * (rng.standard_normal(pos.size) + 1j * rng.standard_normal(pos.size))
        r = d_ns(_branches(pos, R, SIGMA))
        est.append(r.position_um)
        half.append(0.5 * (r.ci_um[1] - r.ci_um[0]))
        inside += r.ci_um[0] <= x0 <= r.ci_um[1]
    spread = float(np.std(est, ddof=1))
    # before: bias +1.9 nm = 5 spreads, half-width 11.7 spreads, coverage 1.000
    assert abs(np.mean(est) - x0) < 0.5 * spread, (np.mean(est) - x0, spread)
    # a Student-t interval on a local fit with 2–7 residual dof: ~2.4–3.2 spreads; 10× was inflation
    assert np.mean(half) < 4 * spread, (np.mean(half), spread)
    assert 0.90 <= inside / n <= 0.99  # the goal (binomial se 0.015 at 200)
