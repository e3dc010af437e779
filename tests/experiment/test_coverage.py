"""The coverage study of benchmarks/coverage.py at small N: every nominal-95 % interval the package
reports (analyze-sweep D-NS, analyze-load f_CR, analyze-contrast D-ESBS of trace, retrace and
average, the adaptive acquisition's D-NS) contains the virtual instrument's truth in at least 80 %
of seeded runs.

With 20 runs a case whose true coverage is 0.95 falls below 0.8 (≥ 5 misses) with probability
≈ 0.003, so a failure here means an interval that does not mean 95 %, not bad luck. The seeds are
fixed: the test is deterministic.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "coverage.py"


@pytest.fixture(scope="module")
def coverage_module():
    sys.path.insert(0, str(BENCH.parent))
    try:
        spec = importlib.util.spec_from_file_location("nullspot_coverage_study", BENCH)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # the study's worker processes (fork) find its functions here
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop("nullspot_coverage_study", None)
        sys.path.remove(str(BENCH.parent))


@pytest.fixture(scope="module")
def study(coverage_module):
    return coverage_module.run(20, jobs=2, kinds=("sweep", "contrast"), loads=(250.0, 1750.0),
                               noises=("noise1x",), fit_cases=False)


def test_every_interval_holds_its_coverage(study):
    scored = {k: v for k, v in study.items() if v["coverage"] is not None}
    assert len(scored) >= 16  # d_ns, f_cr × 2 detections × 2 loads + the D-ESBS on the lever
    low = {k: v["coverage"] for k, v in scored.items() if v["coverage"] < 0.8}
    assert not low, f"intervals below 80 % coverage: {low}"


def test_adaptive_interval_holds_its_coverage(coverage_module):
    """The adaptive acquisition's D-NS at 250 nN (Q ≈ 90: the largest quadrature residue, where the
    interval once collapsed to ~4 nm ignoring its projection axis's error), 15 searches per
    detection: below 0.8 means ≥ 4 misses, probability ≈ 0.005 at a true 0.95."""
    study = coverage_module.run(15, jobs=2, kinds=("adaptive",), loads=(250.0,), noises=("noise1x",),
                                adaptive_n=15, fit_cases=False)
    assert set(study) == {"adaptive/displacement/250nN/noise1x", "adaptive/slope/250nN/noise1x"}
    low = {k: v["coverage"] for k, v in study.items() if v["coverage"] < 0.8}
    assert not low, f"adaptive intervals below 80 % coverage: {low}"
    for k, v in study.items():  # an unbiased estimate: the bias well inside the interval
        assert abs(v["bias"]) < 0.5 * v["half_width"], (k, v)


@pytest.fixture(scope="module")
def study_2um(coverage_module):
    """The D-ESBS at 2 µm position steps (15 images over the same span), where the local quadratic's
    window spans 16 µm: the BIC choice of a line there biased the root by 1–2 standard errors."""
    return coverage_module.run(20, jobs=2, kinds=("contrast",), loads=(250.0, 1750.0),
                               noises=("noise1x",), fit_cases=False, step_um=2.0)


def test_d_esbs_holds_its_coverage_at_2um_steps(study_2um):
    scored = {k: v for k, v in study_2um.items() if v["coverage"] is not None}
    assert len(scored) >= 6  # trace, retrace, average (slope) + trace (displacement) at 250 and 1750 nN
    low = {k: v["coverage"] for k, v in scored.items() if v["coverage"] < 0.8}
    assert not low, f"intervals below 80 % coverage at 2 µm steps: {low}"


def test_intervals_are_not_inflated(study, study_2um):
    """Coverage 1.0 everywhere could hide intervals many times too wide (the fixed per-point error of
    the D-ESBS made them 10–20× the scatter of the estimates, the f_CR's spread over positions
    10–25×): the D-ESBS's and the f_CR's mean half-width stays within
    2.5 × what the runs show, 1.96 × spread + |bias| (20 runs: the spread is known to ±16 %, a
    Student-t interval on 5–7 degrees of freedom is ~1.2× the normal one, a Fieller interval
    is wider where the crossing is shallow)."""
    for k, v in {**study, **study_2um}.items():
        if not k.startswith(("d_esbs", "f_cr")) or v["coverage"] is None or v["spread"] is None:
            continue
        assert v["half_width"] <= 2.5 * (1.96 * v["spread"] + abs(v["bias"])), (k, v)


def test_contact_resonance_is_not_biased(study):
    """analyze-load's f_CR (one pole fitted to every tune) against the model's |f*|: the mean bias
    well inside the half-width (20 runs know the mean to ≈ 0.11 half-widths). Averaging each tune's
    own f0 left 0.14 Hz at 250 nN (displacement) against a spread of 0.09 Hz."""
    cases = {k: v for k, v in study.items() if k.startswith("f_cr/")}
    assert len(cases) == 4
    for k, v in cases.items():
        assert abs(v["bias"]) < 0.5 * v["half_width"], (k, v)


def test_low_load_null_is_not_biased(study):
    """The D-NS at 250 nN (displacement) was 0.05 µm off against a ±0.02 µm interval: the projection
    axis of the complex mode; now the bias (against the modal zero) is inside the half-width."""
    v = study["d_ns/displacement/250nN/noise1x"]
    assert abs(v["bias"]) < v["half_width"], v


def test_zero_beyond_the_free_end_is_not_a_position(tmp_path):
    """A null extrapolated beyond the free end is reported as beyond_free_end with its distance
    (the NCLPt case of the paper), never as a D-NS on the lever; the plots draw it at the end."""
    import numpy as np

    import nullspot as ns
    from nullspot.experiment.figures import plot_contrast, plot_sweep
    from nullspot.experiment.pipeline import analyze_sweep
    from nullspot.experiment.desbs import d_esbs_from_table
    from nullspot.experiment.synthetic import synthetic_sweep

    L = ns.preset("multi75e-g").length
    sw = synthetic_sweep(tmp_path / "s", positions_um=np.arange(0.0, 12.0), x0_m=L - 30e-6, noise=0.02, seed=1)
    free_end = 14.0  # the null (≈ 19.9 µm) lies ≈ 6 µm beyond it
    res = analyze_sweep(sw.paths, log=sw.log, free_end_um=free_end)
    d = res.to_dict()
    assert d["d_ns_um"] is None and d["d_ns_ci_um"] is None
    assert d["beyond_free_end"] is True
    assert abs(d["beyond_free_end_um"] - (sw.d_ns_um - free_end)) < 1.0
    lo, hi = d["beyond_free_end_ci_um"]
    assert lo <= sw.d_ns_um - free_end <= hi
    assert any("beyond the free end" in n for n in d["notes"])
    assert plot_sweep(res, tmp_path / "sweep.png").stat().st_size > 0
    # a free end beyond the null: an ordinary D-NS
    d2 = analyze_sweep(sw.paths, log=sw.log, free_end_um=30.0).to_dict()
    assert d2["beyond_free_end"] is False and d2["d_ns_um"] is not None
    # D-ESBS: contrast C = s_A + s_B crossing zero at 12 µm, positions 0…10, free end at 11 µm
    x = np.arange(0.0, 11.0)
    c = 0.4 * (12.0 - x) + 0.01 * np.cos(3 * x)
    table = {"position_um": x, "trace_a": 5 + 0.5 * c, "trace_b": -5 + 0.5 * c}
    r = d_esbs_from_table(table, free_end_um=11.0)
    out = r.to_dict()
    assert out["d_esbs_um"]["trace"] is None and out["d_esbs_um"]["trace_beyond_free_end"] is True
    assert abs(out["per_scan"]["trace"]["beyond_free_end_um"] - 1.0) < 0.3
    assert plot_contrast(r, tmp_path / "contrast.png").stat().st_size > 0
