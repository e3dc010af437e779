"""Outlier resistance of the per-position fits (issue #15 item 1): spike detection names file and
sample, narrow features shared by the tunes are kept, and the sweep's phase convention is a
consensus that one corrupted tune cannot flip."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from nullspot.experiment import DataWarning
from nullspot.experiment.branches import find_spikes, fit_branches
from nullspot.experiment.dns import d_ns
from nullspot.experiment.spectrogram import spectrogram_from_files


@pytest.fixture(scope="module")
def spec(sweep):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        s, _ = spectrogram_from_files(sweep.paths)
    return s


def test_no_spikes_in_clean_tunes_and_each_spike_found(spec):
    """No false spike in the 30 clean synthetic tunes (3 % noise, resonance over a few bins); a
    spike of 5× the local level at a random sample of each tune is found, and only it."""
    H = spec["response"].values
    assert not any(find_spikes(h).any() for h in H)
    rng = np.random.default_rng(0)
    for h in H:
        i = int(rng.integers(0, h.size))
        g = h.copy()
        g[i] = g[i] + 5 * np.median(np.abs(h)) * np.exp(1j * rng.uniform(0, 2 * np.pi))
        assert list(np.flatnonzero(find_spikes(g))) == [i]


def test_spike_named_and_excluded(spec):
    """A spike of 10³× the background in one tune is named (file, sample, frequency) in a
    DataWarning, counted in spike_count, and leaves the branches as they were without it."""
    clean = fit_branches(spec)
    bad = spec.copy(deep=True)
    k, i = 7, 123
    bad["response"].values[k, i] *= 1e3
    bad["amplitude"].values[k, i] *= 1e3
    with pytest.warns(DataWarning, match=rf"Tune_Synth_X7000\S*_0007.txt \(position 7 µm\): "
                                         rf"spike at sample {i} \("):
        br = fit_branches(bad)
    assert int(br["spike_count"][k]) == 1 and int(br["spike_count"].sum()) == 1
    ok = np.isfinite(clean["resonance_hz"].values)
    assert np.allclose(br["resonance_hz"].values[ok], clean["resonance_hz"].values[ok],
                       atol=3 * np.nanmax(clean["resonance_hz_se"].values))


def test_narrow_feature_shared_by_the_tunes_is_kept(spec):
    """A one-bin feature at the same frequency in every tune (a pickup line, an under-sampled
    peak) is the instrument's, not a corruption: it is not removed."""
    bad = spec.copy(deep=True)
    level = np.median(np.abs(bad["response"].values), axis=1)
    bad["response"].values[:, 300] += 6 * level
    bad["amplitude"].values[:] = np.abs(bad["response"].values)
    assert all(find_spikes(h)[300] for h in bad["response"].values)  # each alone looks like one
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        br = fit_branches(bad)
    assert int(br["spike_count"].sum()) == 0


def test_one_conjugated_tune_does_not_flip_the_sweep(spec, sweep):
    """The tune with the tallest peak written with the opposite phase sign: the old rule (the
    convention of the single tallest peak) would re-wire the whole sweep; the vote of the five
    tallest outvotes it, names its position, and the D-NS stays inside the clean interval."""
    clean = d_ns(fit_branches(spec))
    amp = spec["amplitude"].values
    k = int(np.argmax(amp.max(axis=1) / np.median(amp, axis=1)))
    bad = spec.copy(deep=True)
    bad["response"].values[k] = np.conj(bad["response"].values[k])
    with pytest.warns(DataWarning, match=rf"phase convention outvoted at position\(s\) "
                                         rf"{spec['position'].values[k]:g} µm \(4 of 5"):
        br = fit_branches(bad)
    assert br.attrs["phase_convention"] == fit_branches(spec).attrs["phase_convention"]
    res = d_ns(br)
    assert clean.ci_um[0] <= res.position_um <= clean.ci_um[1]
    assert clean.ci_um[0] <= sweep.d_ns_um <= clean.ci_um[1]
