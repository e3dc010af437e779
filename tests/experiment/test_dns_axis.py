"""The D-NS interval includes the error of its estimated projection axis (issue #10: the adaptive
search's interval collapsed once its positions clustered round the null).

Near the null a damped mode's resonant peak is R(x) ≈ A·(x − x_n) + iB (quadrature residue B).
d_ns projects R on arg dR/dx fitted from the same positions; from a short cluster of positions that
direction is uncertain by δθ and the zero moves by (B/|A|)·δθ. Closed-form check: the spread of the
estimates over seeded noise against the reported standard error.
"""

import numpy as np
import xarray as xr

from nullspot.experiment.dns import d_ns


def _branches(pos, R, sigma):
    n = pos.size
    cov = np.broadcast_to(np.eye(2) * sigma**2, (n, 2, 2)).copy()
    nan = np.full(n, np.nan)
    return xr.Dataset({"peak_re": ("position", R.real), "peak_im": ("position", R.imag),
                       "peak_cov": (("position", "component", "component2"), cov),
                       "resonance_hz": ("position", nan), "resonance_hz_se": ("position", nan),
                       "antiresonance_hz": ("position", nan), "antiresonance_hz_se": ("position", nan)},
                      coords={"position": pos})


def test_interval_holds_for_a_cluster_round_the_null():
    x_n, A, B, sigma = 10.0, np.exp(0.3j), 0.5j * np.exp(0.3j), 0.01  # B/|A| = 0.5 µm
    # four coarse positions and a cluster of 9 in ±0.4 µm (an adaptive search's design): d_ns
    # fits the 8 positions nearest the null
    pos = np.round(np.r_[7.0, 8.0, np.arange(9.6, 10.45, 0.1), 12.0, 13.0], 6)
    rng = np.random.default_rng(5)
    est, se, inside = [], [], 0
    for _ in range(400):
        R = A * (pos - x_n) + B + sigma * (rng.standard_normal(pos.size) + 1j * rng.standard_normal(pos.size))
        r = d_ns(_branches(pos, R, sigma))
        est.append(r.position_um)
        se.append(r.signed.stderr)
        inside += r.ci_um[0] <= x_n <= r.ci_um[1]
    spread = float(np.std(est, ddof=1))
    # without the axis term the stated error was 0.0044 µm against a spread of 0.0093 µm: the
    # axis's share (B/|A|)·δθ, δθ ≈ σ/(|A|·√Σ(x−x̄)²) ≈ 0.016 rad over the cluster, dominates
    assert 0.8 < np.mean(se) / spread < 1.3, (np.mean(se), spread)
    assert 0.92 <= inside / 400 <= 0.98  # binomial se 0.011 around 0.95
