"""Analysis: DHO fit, D-NS from synthetic solver sweeps, D-ESBS from synthetic domain images,
load series. Truth comes from the core solver (``nullspot.operating_points`` / channel fields)."""

from __future__ import annotations


import numpy as np
import pytest

from nullspot.experiment import (analyze_load, analyze_sweep, contrast_table,
                                 d_esbs, d_esbs_from_table, fit_dho, load_images, saturation_onset)
from nullspot.experiment.synthetic import default_contact, synthetic_sweep


def test_dho_fit_recovers_parameters_with_honest_errors():
    """Complex DHO + background at 1 % noise: f0, Q, |R| within 4 standard errors."""
    rng = np.random.default_rng(3)
    f = np.linspace(300e3, 420e3, 800)
    f0, q, A = 358e3, 280.0, 2e-5 * np.exp(0.7j)
    bg = 4e-4 * np.exp(2.0j) + 1e-5 * (f - 360e3) / 60e3
    h = A * f0**2 / (f0**2 - f**2 + 1j * f * f0 / q) + bg
    h = np.conj(h)  # the Asylum phase convention
    errs = []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        hn = h + 4e-6 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        fit = fit_dho(f, hn)
        assert fit.conjugate
        errs.append(((fit.frequency - f0) / fit.frequency_se, (fit.q - q) / fit.q_se,
                     (fit.amplitude - abs(A) * q) / fit.amplitude_se))
    errs = np.abs(np.array(errs))
    assert errs.max() < 4.0, errs
    assert fit.frequency == pytest.approx(f0, rel=2e-5) and fit.q == pytest.approx(q, rel=0.02)


def test_dns_recovered_within_interval(sweep):
    """30 positions × 1000 points, 3 % noise (the sample's level): the D-NS interval contains the
    core's D-NS (|z| minimum on resonance) and the estimate is within 0.1 µm of it."""
    res = analyze_sweep(sweep.paths, log=sweep.log)
    d = res.dns
    assert d.inside_span and d.method == "signed resonant response"
    assert d.ci_um[0] <= sweep.d_ns_um <= d.ci_um[1], (d.position_um, d.ci_um, sweep.d_ns_um)
    assert abs(d.position_um - sweep.d_ns_um) < 0.1
    assert d.ci_um[1] - d.ci_um[0] < 0.5  # informative, not just wide
    # branch crossing agrees within 0.5 µm and its own interval contains the truth
    assert abs(d.branches.position - sweep.d_ns_um) < 0.5
    assert d.branches.ci[0] <= sweep.d_ns_um <= d.branches.ci[1]
    # resonance: within 0.1 % of the core's f_CR and Q within 10 %
    fr = res.branches["resonance_hz"].values
    assert np.nanmedian(fr) == pytest.approx(sweep.f_cr_hz, rel=1e-3)
    assert np.nanmedian(res.branches["q_factor"].values) == pytest.approx(sweep.q_factor, rel=0.1)
    st = res.branches["antiresonance_status"].values
    assert (st == "found").sum() >= 25


def test_dns_outside_span_is_extrapolated(tmp_path):
    """The NCLPt case: the null beyond the measured positions → flagged, extrapolated, and the
    interval still contains the truth."""
    import nullspot as ns

    L = ns.preset("multi75e-g").length
    # positions 0..11 µm from 30 µm before the free end: the null (≈10 µm from the end) lies
    # ≈9 µm beyond the last position
    sw = synthetic_sweep(tmp_path, positions_um=np.arange(0.0, 12.0), x0_m=L - 30e-6, noise=0.02,
                         seed=2)
    assert sw.d_ns_um > 15
    res = analyze_sweep(sw.paths, log=sw.log)
    d = res.dns
    assert not d.inside_span and any("extrapolated" in n for n in d.notes)
    assert d.ci_um[0] <= sw.d_ns_um <= d.ci_um[1]
    assert abs(d.position_um - sw.d_ns_um) < 1.0


def test_desbs_recovered_from_images(images):
    """Synthetic PFM images (friction offsets ±, 1 pm/pixel noise): each of trace, retrace,
    average within its interval (+0.1 µm for the residual curvature bias) and within 0.4 µm of
    the truth; gradient within 10 %, signal within 3 %."""
    ims, pos, skipped = load_images(images.paths)
    assert not skipped and list(pos) == list(images.positions_um)
    res = d_esbs(contrast_table(ims, pos))
    for k in ("trace", "retrace", "average"):
        zc = res.crossings[k]
        truth = images.d_esbs_um[k]
        assert zc.ci[0] - 0.1 <= truth <= zc.ci[1] + 0.1, (k, zc.position, zc.ci, truth)
        assert abs(zc.position - truth) < 0.4
    assert res.crossings["trace"].position < res.crossings["retrace"].position  # friction split
    assert abs(res.gradient_pm_per_um["average"]) == pytest.approx(images.gradient_pm_per_um, rel=0.1)
    assert res.signal_pm["average"] == pytest.approx(images.amplitude_pm, rel=0.03)
    pct = 100 * images.gradient_pm_per_um / images.amplitude_pm
    assert abs(res.gradient_pct_per_um["average"]) == pytest.approx(pct, rel=0.1)
    # linear contrast: spot variation = |gradient| × spot / signal
    assert res.spot_variation_pct["average"] == pytest.approx(4.0 * pct, rel=0.15)


def test_desbs_with_user_mask_and_from_table(images, tmp_path):
    ims, pos, _ = load_images(images.paths)
    auto = d_esbs(contrast_table(ims, pos))
    user = d_esbs(contrast_table(ims, pos, mask=images.mask))
    for k in ("trace", "retrace", "average"):
        assert user.crossings[k].position == pytest.approx(auto.crossings[k].position, abs=0.05)
    t = user.table
    csv = tmp_path / "means.csv"
    import pandas as pd

    pd.DataFrame({"position_um": t["position"].values, "trace_a": t["trace_a"].values,
                  "trace_b": t["trace_b"].values, "retrace_a": t["retrace_a"].values,
                  "retrace_b": t["retrace_b"].values}).to_csv(csv, index=False)
    tab = d_esbs_from_table(csv)
    for k in ("trace", "retrace", "average"):
        assert tab.crossings[k].position == pytest.approx(user.crossings[k].position, abs=0.05)
    # amplitudes only (equal-amplitude curves of Fig. 3e): the same crossing to 0.3 µm
    amp = d_esbs_from_table({"position_um": t["position"].values,
                             "trace_a": t["trace_amp_a"].values, "trace_b": t["trace_amp_b"].values})
    assert amp.crossings["trace"].position == pytest.approx(user.crossings["trace"].position, abs=0.3)


def test_saturation_onset():
    L = [250, 750, 1250, 1750, 2500, 3500]
    f = [340e3, 352e3, 357e3, 358.5e3, 359.0e3, 359.2e3]
    s = saturation_onset(L, f)
    assert s["saturated"] and s["onset_nN"] == 1250
    s = saturation_onset(L[:3], f[:3], slope_fraction=0.2)
    assert not s["saturated"]


@pytest.fixture
def three_loads(tmp_path):
    pytest.importorskip("igorwriter")
    from nullspot.experiment.synthetic import synthetic_images

    truth = {}
    for load, k in ((250, 3e3), (750, 1e4), (1250, 3e4)):
        d = tmp_path / f"{load}nN"
        sw = synthetic_sweep(d, contact=default_contact(k), positions_um=np.arange(0.0, 30.0, 2.0),
                             load_nn=load, noise=0.02, n_freq=400, seed=load)
        synthetic_images(d, contact=default_contact(k), positions_um=np.arange(0.0, 30.0, 2.0),
                         shape=(16, 128), seed=load)
        truth[load] = sw
    return tmp_path, truth


def test_load_series_parses_each_log_once(three_loads, file_reads):
    """The load discovery, the sweep and the contrast analysis of a folder share one parse of its
    log (it was parsed three times)."""
    import nullspot.experiment.io.files as files_module
    import nullspot.experiment.load as load_module

    run, _ = three_loads
    file_reads(files_module, "read_log")
    reads = file_reads(load_module, "read_log")
    series = analyze_load(run)
    assert all(c is not None for c in series.contrasts) and np.all(np.isfinite(series.f_cr_hz))
    assert len(reads) == 3 and set(reads.values()) == {1}, reads


def test_load_series(three_loads):
    """Three loads (stiffer contact at higher load): f_CR rises, D-NS per load within 0.1 µm of
    the solver's, images give a D-ESBS per load."""
    run, truth = three_loads
    series = analyze_load(run)
    assert list(series.loads_nn) == [250, 750, 1250]
    assert np.all(np.diff(series.f_cr_hz) > 0)
    for k, load in enumerate(series.loads_nn):
        assert series.f_cr_hz[k] == pytest.approx(truth[load].f_cr_hz, rel=1e-3)
        assert abs(series.sweeps[k].dns.position_um - truth[load].d_ns_um) < 0.1
        assert series.contrasts[k] is not None
    d = series.to_dict()
    assert len(d["loads"]) == 3 and "domain_amplitude_pm" in d["loads"][0]
    # one pole shared by the tunes describes the solver's spectrograms (2 % white noise): χ²ᵣ within
    # 1 ± 0.15 (≥ 1100 degrees of freedom: its standard deviation is ≤ 0.043) and no misfit note
    for row in d["loads"]:
        assert abs(row["f_cr_chi2_reduced"] - 1) < 0.15, row["f_cr_note"]
        assert "does not describe" not in row["f_cr_note"]


def test_real_sweep_dns(real_dir):
    """The sample (positions 0, 10, 25 µm): resonance 357–359 kHz with Q of a few hundred (the
    README), antiresonance above the resonance at 0 and 10 µm and below it at 25 µm, so the D-NS
    lies between 10 and 25 µm and the signed-response and branch estimates agree within 1 µm."""
    res = analyze_sweep([real_dir])
    fr = res.branches["resonance_hz"].values
    assert np.all((fr > 356e3) & (fr < 360e3))
    q = res.branches["q_factor"].values
    assert np.all((q > 100) & (q < 1000))
    fa = res.branches["antiresonance_hz"].values
    assert fa[0] > fr[0] and fa[1] > fr[1] and fa[2] < fr[2]
    d = res.dns
    assert d.inside_span and 10 < d.position_um < 25
    assert abs(d.branches.position - d.position_um) < 1.0
    assert d.ci_um[0] < d.position_um < d.ci_um[1]


def test_branches_name_the_position_a_dho_fit_cannot_use(tmp_path):
    """A tune too short for the DHO fit (core ParameterError) is an AnalysisError naming the
    position, so a load series skips that sweep instead of stopping."""
    from nullspot.experiment import AnalysisError, fit_branches, read_tune, spectrogram, write_tune

    f = np.linspace(350e3, 360e3, 7)
    tunes = [read_tune(write_tune(tmp_path / f"t{k}.txt", f, 1 + 0 * f, 0 * f)) for k in range(2)]
    with pytest.raises(AnalysisError, match=r"position 0 µm: a DHO fit needs at least 8"):
        fit_branches(spectrogram(tunes, [0.0, 1.0]))


def test_fieller_interval_is_the_set_where_the_fit_is_not_zero():
    """The Fieller interval of a fitted quadratic's root against a brute-force scan of
    |ŷ(x)| ≤ q·sd(ŷ(x)) on a 1e-4 µm grid (the definition, computed independently); for a steep
    crossing it agrees with the delta method, for a shallow one it is asymmetric and wider."""
    from nullspot.experiment.roots import fieller_interval, fit_poly, zero_crossing

    x = np.arange(0.0, 10.0)
    for root, slope, noise, seed in ((6.2, 3.0, 0.05, 0), (8.5, 0.3, 0.5, 1)):
        rng = np.random.default_rng(seed)
        y = slope * (x - root) + 0.02 * (x - 5) ** 2 + noise * rng.standard_normal(x.size)
        zc, fit = zero_crossing(x, y, None, degree=2, local=None, interval="fieller")
        q = 2.5
        grid = np.arange(-5.0, 15.0, 1e-4)
        inside = np.abs(fit(grid)) <= q * fit.std(grid)
        i0 = int(np.argmin(np.abs(grid - zc.position)))
        lo, hi = i0, i0
        while lo > 0 and inside[lo - 1]:
            lo -= 1
        while hi < grid.size - 1 and inside[hi + 1]:
            hi += 1
        fl = fieller_interval(fit, zc.position, q, (-5.0, 15.0))
        assert fl[0] == pytest.approx(grid[lo], abs=2e-4) and fl[1] == pytest.approx(grid[hi], abs=2e-4)
        assert zc.method == "fieller" and zc.ci[0] < zc.position < zc.ci[1]
        delta = zero_crossing(x, y, None, degree=2, local=None, interval="delta")[0]
        ratio = (zc.ci[1] - zc.ci[0]) / (delta.ci[1] - delta.ci[0])
        upper_over_lower = (zc.ci[1] - zc.position) / (zc.position - zc.ci[0])
        if slope > 1:  # relative slope error < 1 %: the two intervals coincide
            assert ratio == pytest.approx(1.0, abs=0.02) and upper_over_lower == pytest.approx(1.0, abs=0.02)
        else:  # a shallow crossing near the last position: longer toward the extrapolated side
            assert ratio > 1.1 and upper_over_lower > 1.3


def test_contrast_images_are_segmented_once(images, monkeypatch):
    """analyze_contrast segments each phase image once: screen_images' labels feed the consensus
    mask (review: the screening and consensus_masks segmented every image twice)."""
    from nullspot.experiment import pipeline, segmentation
    import nullspot.experiment.contrast as contrast_mod

    calls = []
    real = segmentation.segment_domains

    def counted(ph, **kw):
        calls.append(1)
        return real(ph, **kw)

    monkeypatch.setattr(segmentation, "segment_domains", counted)
    monkeypatch.setattr(contrast_mod, "segment_domains", counted)
    res, skipped = pipeline.analyze_contrast(images.paths)
    n_images = len(images.paths)
    assert not skipped and res.crossings["average"].position is not None
    assert len(calls) == 2 * n_images  # trace and retrace phase, once each
