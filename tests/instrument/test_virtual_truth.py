"""truth.json of a virtual instrument whose contact drifts along the sweep (issue #10).

With ``stiffness_drift_per_um`` ≠ 0 (the realistic preset ``virtual:real``: k* +3.3e-3 per µm) the
tune at stage position x sees the contact state k*(x). The point a sweep measures is therefore the
drift-consistent fixed point x = NS(k*(x)), not the NS of the undrifted contact (at 1000 nN they
are 0.30 µm apart: 28.283 against 28.585 µm, while the D-NS intervals are nm wide).
"""

import numpy as np
import pytest

from nullspot.instrument.virtual import VirtualConfig, VirtualInstrument, realistic_config


def _frozen(vi: VirtualInstrument, load_nn: float, position_um: float) -> VirtualInstrument:
    """The same instrument with its contact frozen at the state it has at ``position_um``."""
    k = vi.contact_at(load_nn, position_um).normal_stiffness
    return vi.with_config(stiffness_table=((1.0, k), (1e6, k)), stiffness_drift_per_um=0.0)


@pytest.mark.parametrize("detection", ["displacement", "slope"])
def test_drifting_truth_is_the_drift_consistent_fixed_point(detection):
    vi = VirtualInstrument(realistic_config(detection=detection))
    span = (0.0, 29.0)
    t = vi.truth(1000.0, span)
    # the contact frozen at the reported NS has its own NS there (the fixed point's definition,
    # computed independently by the undrifted code path); 1e-3 µm = 10× the iteration's stop
    # tolerance, 100× below the stage resolution
    frozen = _frozen(vi, 1000.0, t["ns_um"]).truth(1000.0, span)
    assert abs(frozen["ns_um"] - t["ns_um"]) < 1e-3, (frozen["ns_um"], t["ns_um"])
    assert frozen["k_star_n_per_m"] == pytest.approx(t["k_star_at_ns_n_per_m"], rel=1e-12)
    assert frozen["f_cr_hz"] == pytest.approx(t["f_cr_at_ns_hz"], rel=1e-12)
    assert abs(frozen["ns_tune_min_um"] - t["ns_tune_min_um"]) < 1e-3
    # the blind spots too, each at its own position
    for name, x in t["esbs_um"].items():
        if x is not None:
            assert abs(_frozen(vi, 1000.0, x).truth(1000.0, span)["esbs_um"][name] - x) < 1e-3, name
    # the undrifted NS (the old truth) is far from it: 0.3 µm (displacement), ≥ 0.05 µm (slope)
    undrifted = _frozen(vi, 1000.0, 0.0).truth(1000.0, span)
    assert abs(undrifted["ns_um"] - t["ns_um"]) > 0.05
    # ... and it is the calibration point's contact that k_star/f_cr/q still report
    assert undrifted["f_cr_hz"] == pytest.approx(t["f_cr_hz"], rel=1e-12)


def test_drifting_truth_is_where_the_sweep_sees_the_minimum():
    """Independent of the fixed-point iteration: the minimum over x of the noiseless tune signal at
    x, taken with the contact at x and at that contact's own natural frequency, lies at the
    reported ``ns_tune_min_um`` (same definition; the modal ``ns_um`` is 0.4 nm from it here). Tolerance 1 nm: the minimum of |z(x, k*(x))| and the
    fixed point differ only at second order in the drift (measured: 2e-6 µm), and the parabola
    through |z|² at three samples 20 nm apart places the minimum to well below that."""
    from nullspot.resonance import resonances
    from nullspot.solver import BeamModel

    vi = VirtualInstrument(realistic_config())
    t = vi.truth(1000.0, (0.0, 29.0))
    c = vi.config
    ps = np.linspace(t["ns_tune_min_um"] - 0.6, t["ns_tune_min_um"] + 0.6, 61)
    amp = []
    for p in ps:
        contact = vi.contact_at(1000.0, p)
        f = resonances(BeamModel(c.probe, contact, c.model))[0].natural_frequency
        d = vi.detected(contact, [f], [vi.x_of(p)])
        amp.append(abs(d["piezo"][0, 0] + d["es"][0, 0]))
    i = int(np.argmin(amp))
    assert 0 < i < ps.size - 1
    a, b, cc = np.polyfit(ps[i - 1:i + 2], np.array(amp[i - 1:i + 2]) ** 2, 2)  # |z|² is smooth at its minimum
    assert abs(-b / (2 * a) - t["ns_tune_min_um"]) < 1e-3, (-b / (2 * a), t["ns_tune_min_um"])


def test_undrifted_truth_is_unchanged():
    vi = VirtualInstrument(VirtualConfig())
    t = vi.truth(1000.0, (0.0, 29.0))
    assert t["k_star_at_ns_n_per_m"] == t["k_star_n_per_m"] and t["f_cr_at_ns_hz"] == t["f_cr_hz"]


def test_ns_is_the_modal_zero_not_the_tune_minimum():
    """``ns_um`` is the modal zero, what the resonance fits of a sweep measure; the minimum of |z| at
    f_CR (``ns_tune_min_um``) includes the non-resonant background. Independent route: near-noiseless
    tunes (noise floor / 100) 0.1 µm apart round the null, the package's oscillator fits, and the
    minimum of the fitted peaks' |R|² (a parabola through the three lowest) — at 250 nN (Q ≈ 90,
    where the two definitions differ most) it lies at ``ns_um`` within 0.3 nm (the fitted peak is
    ∝ the residue to 1e-5), not at the tune minimum (> 3 nm away)."""
    import xarray as xr

    from nullspot.experiment.branches import fit_branches
    from nullspot.experiment.spectrogram import spectrogram

    vi = VirtualInstrument(VirtualConfig(noise_pm_per_rthz=VirtualConfig().noise_pm_per_rthz / 100))
    t = vi.truth(250.0, (0.0, 29.0))
    assert abs(t["ns_tune_min_um"] - t["ns_um"]) > 3e-3
    pos = np.round(t["ns_um"] + np.arange(-0.5, 0.51, 0.1), 4)
    vi.set_load(250.0)
    tunes = []
    for p in pos:
        vi.move_laser(float(p))
        tn = vi.acquire_tune(t["f_cr_hz"] - 60e3, t["f_cr_hz"] + 60e3, 1000)
        tunes.append(xr.Dataset({"amplitude": ("frequency", tn.amplitude_v), "phase": ("frequency", tn.phase_deg)},
                                coords={"frequency": tn.frequency_hz}))
    br = fit_branches(spectrogram(tunes, pos))
    r2 = br["peak_re"].values ** 2 + br["peak_im"].values ** 2
    i = int(np.argmin(r2))
    assert 0 < i < pos.size - 1
    a, b, _ = np.polyfit(pos[i - 1:i + 2], r2[i - 1:i + 2], 2)  # |R|² is a parabola near its minimum
    assert abs(-b / (2 * a) - t["ns_um"]) < 3e-4, (-b / (2 * a), t["ns_um"], t["ns_tune_min_um"])


@pytest.mark.parametrize("load_nn", [250.0, 1000.0])
def test_truth_pole_is_what_the_measured_f_cr_estimates(load_nn):
    """truth.json's ``f_cr_pole_hz`` (|f*|) is what analyze-load's shared-oscillator f_CR measures:
    within 4 of its standard errors; the package's f_CR (``f_cr_hz``, the peak of |z(L/2)|, 1.3–5.4 Hz
    lower) is tens of standard errors away (measured 35–47), so a report comparing the two must use the pole."""
    from nullspot.experiment.branches import fit_branches

    vi = VirtualInstrument(VirtualConfig(seed=3))
    a = fit_branches(vi.sweep_spectrogram(load_nn, np.arange(0.0, 30.0, 1.0))).attrs
    t = vi.truth(load_nn, (0.0, 29.0))
    assert abs(a["f_cr_hz"] - t["f_cr_pole_hz"]) < 4 * a["f_cr_se_hz"]
    assert abs(a["f_cr_hz"] - t["f_cr_hz"]) > 10 * a["f_cr_se_hz"]
