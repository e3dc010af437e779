"""Mutation suite (issue #15): damaged copies of the real sample and of the solver's synthetic
tunes and images. Every mutant is analysed to within the clean result's 95 % interval, has the
damaged file skipped and named, or is refused with one ``error:`` line — never a traceback and
never a confident answer outside the clean interval that names nothing.

A single corrupted sample is stricter (item 1): it must leave the D-NS inside the clean interval
and be named (file and sample) in the JSON ``warnings``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from . import mutants as mu

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def _dns(d):
    return d.get("d_ns_um")


def _desbs(d):
    return (d.get("d_esbs_um") or {}).get("average")


def _clean(args, key):
    rc, out, err, tb = mu.run_cli(args)
    assert tb is None and rc == 0, (err, tb)
    d = json.loads(out)
    ci = d["d_ns_ci_um"] if key is _dns else d["d_esbs_um"]["average_ci_um"]
    assert ci is not None and ci[0] <= key(d) <= ci[1]
    return d, tuple(ci)


def _check(outcomes, allowed=("correct", "named", "refused")):
    table = mu.table(outcomes)
    print("\n" + table)
    bad = [o for o in outcomes if o.verdict not in allowed]
    assert not bad, table + "\n" + "\n".join(f"{o.category} / {o.name}: {o.verdict}: {o.detail}" for o in bad)


# --------------------------------------------------------------------------------------------
# real sample: single-sample spikes (item 1)


def test_single_sample_spikes_real(real_dir, tmp_path):
    """40 random single-sample spikes (amplitude +0.01–5 V, ×10–10⁴, or a random phase) in one of
    the real tunes: the D-NS stays inside the clean interval, and every amplitude spike is named
    (file and sample) in the JSON warnings."""
    d0, ci = _clean(["analyze-sweep", str(real_dir), "--json"], _dns)
    rng = np.random.default_rng(15)
    tunes = sorted(real_dir.glob("Tune*.txt"))
    outcomes = []
    for t in range(40):
        folder = mu.copy(real_dir, tmp_path / f"s{t}")
        f = folder / tunes[int(rng.integers(len(tunes)))].name
        raw, what = mu.spike(f.read_bytes(), rng)
        f.write_bytes(raw)
        o = mu.judge("spike (real)", f"{f.name}: {what}", ["analyze-sweep", str(folder), "--json"],
                     ci, _dns, [f.name], must_be_correct=True)
        outcomes.append(o)
        if o.verdict == "correct" and what.startswith("amplitude"):
            _, out, _, _ = mu.run_cli(["analyze-sweep", str(folder), "--json"])
            w = " ".join(json.loads(out)["warnings"])
            sample = what.rsplit(" ", 1)[1]
            assert f.name in w and f"sample {sample}" in w, (what, w)
    _check(outcomes, allowed=("correct",))


# --------------------------------------------------------------------------------------------
# real sample: damaged tunes and logs


def test_damaged_tunes_and_logs_real(real_dir, tmp_path):
    """Truncation, bit flips, encodings, missing/extra/reordered columns in one tune; deleted,
    shuffled, negated, nm-scaled, offset rows and damaged cells in the log."""
    d0, ci = _clean(["analyze-sweep", str(real_dir), "--json"], _dns)
    rng = np.random.default_rng(151)
    tunes = sorted(real_dir.glob("Tune*.txt"))
    outcomes = []

    def one(category, name, damage, k, which=None):
        folder = mu.copy(real_dir, tmp_path / f"m{k}")
        f = folder / tunes[int(rng.integers(len(tunes))) if which is None else which].name
        f.write_bytes(damage(f.read_bytes()))
        outcomes.append(mu.judge(category, f"{f.name}: {name}", ["analyze-sweep", str(folder), "--json"],
                                 ci, _dns, [f.name]))

    k = 0
    for _ in range(8):
        n = int(rng.integers(1, 30_000))
        one("truncation", f"cut at byte {n}", lambda r, n=n: r[:min(n, len(r) - 1)], k)
        k += 1
    for _ in range(12):
        seed = int(rng.integers(2**31))
        one("byte flip", f"seed {seed}", lambda r, s=seed: mu.flip_byte(r, np.random.default_rng(s))[0], k)
        k += 1
    for which in range(len(tunes)):  # every tune: the damage matters more near the null
        for name, fn in mu.ENCODINGS.items():
            one("encoding", name, fn, k, which)
            k += 1
        for name, fn in mu.COLUMNS.items():
            one("columns", name, fn, k, which)
            k += 1
    for name in mu.LOGS:
        folder = mu.copy(real_dir, tmp_path / f"m{k}")
        log = mu.mutate_log(folder, name, rng)
        outcomes.append(mu.judge("log/file mismatch", name, ["analyze-sweep", str(folder), "--json"],
                                 ci, _dns, [log.name]))
        k += 1
    _check(outcomes)
    # the log/name disagreements are refused, naming both sources
    for o in outcomes:
        if o.name in ("log row deleted", "log rows shuffled", "log positions negated",
                      "log positions in nm", "log positions offset 1 µm"):
            assert o.verdict == "refused" and "Tune_LaserSweep_" in o.detail and ".csv row" in o.detail, o


def test_positions_from_chooses_the_source(real_dir, tmp_path):
    """--positions-from names recovers the clean D-NS from a log in nm; --positions-from log uses
    the log and warns naming the file names it overrode; both are reported in JSON warnings."""
    d0, ci = _clean(["analyze-sweep", str(real_dir), "--json"], _dns)
    folder = mu.copy(real_dir, tmp_path / "nm")
    mu.mutate_log(folder, "log positions in nm", np.random.default_rng(0))
    rc, out, err, tb = mu.run_cli(["analyze-sweep", str(folder), "--json", "--positions-from", "names"])
    assert rc == 0 and tb is None, err
    d = json.loads(out)
    assert d["d_ns_um"] == pytest.approx(d0["d_ns_um"], abs=1e-9) and d["position_source"] == "file name"
    assert any("looks like nm" in w for w in d["warnings"]) and "warning: " in err
    rc, out, err, tb = mu.run_cli(["analyze-sweep", str(folder), "--json", "--positions-from", "log"])
    d = json.loads(out)
    assert rc == 0 and d["positions_um"] == [0.0, 10000.0, 25000.0]
    assert any("Tune_LaserSweep_X10000" in w for w in d["warnings"])
    rc, out, err, tb = mu.run_cli(["analyze-sweep", str(folder), "--json", "--positions-from", "both"])
    assert rc == 2 and err.count("error:") == 1 and "--positions-from" in err


# --------------------------------------------------------------------------------------------
# virtual instrument (solver) sweep: spikes across 30 positions


def test_single_sample_spikes_synthetic(tmp_path):
    """Spikes in the solver's 30-position sweep (3 % noise): the D-NS stays inside the clean
    interval (which contains the truth)."""
    from nullspot.experiment.synthetic import synthetic_sweep

    sw = synthetic_sweep(tmp_path / "clean", noise=0.03, seed=3, n_freq=400)
    clean = sw.paths[0].parent
    d0, ci = _clean(["analyze-sweep", str(clean), "--json"], _dns)
    assert ci[0] <= sw.d_ns_um <= ci[1]
    rng = np.random.default_rng(7)
    outcomes = []
    for t in range(8):
        folder = mu.copy(clean, tmp_path / f"s{t}")
        # near the null the resonance vanishes: damage there tests the consensus, not the peak
        f = folder / sw.paths[int(rng.integers(len(sw.paths)))].name
        raw, what = mu.spike(f.read_bytes(), rng)
        f.write_bytes(raw)
        outcomes.append(mu.judge("spike (synthetic)", f"{f.name}: {what}",
                                 ["analyze-sweep", str(folder), "--json"], ci, _dns, [f.name],
                                 must_be_correct=True))
    _check(outcomes, allowed=("correct",))


def test_damaged_logs_synthetic(sweep, tmp_path):
    """The log mutations on the solver's 30-position sweep (runs without the real sample): every
    disagreement with the file names is refused naming both; --positions-from names recovers
    the clean answer from each of them."""
    clean = sweep.paths[0].parent
    d0, ci = _clean(["analyze-sweep", str(clean), "--json"], _dns)
    rng = np.random.default_rng(152)
    outcomes = []
    for k, name in enumerate(mu.LOGS):
        folder = mu.copy(clean, tmp_path / f"l{k}")
        log = mu.mutate_log(folder, name, rng)
        outcomes.append(mu.judge("log/file mismatch (synth.)", name,
                                 ["analyze-sweep", str(folder), "--json"], ci, _dns, [log.name]))
        if name in ("log row deleted", "log rows shuffled", "log positions negated",
                    "log positions in nm", "log positions offset 1 µm", "log without position column"):
            assert outcomes[-1].verdict == "refused" and "--positions-from" in outcomes[-1].detail
            rc, out, err, tb = mu.run_cli(["analyze-sweep", str(folder), "--json",
                                           "--positions-from", "names"])
            assert rc == 0 and tb is None, err
            assert json.loads(out)["d_ns_um"] == pytest.approx(d0["d_ns_um"], abs=1e-9), name
    _check(outcomes)


# --------------------------------------------------------------------------------------------
# virtual instrument images: damaged .ibw and image logs


def _image_log(folder, paths, positions, name="images_log.csv"):
    from nullspot.experiment.io import write_log

    rows = [{"position_x_um": p, "image_path": f"C:\\data\\{q.name}"} for p, q in zip(positions, paths)]
    return write_log(folder / name, rows)


def _relayer(path, fn):
    """Rewrite an .ibw with its layers passed through ``fn(dict) -> dict``."""
    from nullspot.experiment.io import read_ibw, write_ibw

    ds = read_ibw(path)
    layers = fn({k: ds[k].values for k in ds.data_vars})
    write_ibw(path, layers, scan_size_m=float(ds.attrs["scan_size_m"]))


def test_damaged_images(images, tmp_path):
    """Truncated and bit-flipped .ibw, one image without retrace layers, one with a single-domain
    phase, one of another shape, duplicate or missing positions, a log without positions."""
    clean = images.paths[0].parent
    d0, ci = _clean(["analyze-contrast", str(clean), "--json"], _desbs)
    rng = np.random.default_rng(153)
    outcomes = []
    names = [p.name for p in images.paths]

    def one(category, name, damage, k, extra=()):
        folder = mu.copy(clean, tmp_path / f"i{k}")
        target = folder / names[int(rng.integers(3, len(names) - 3))]
        damage(target)
        outcomes.append(mu.judge(category, f"{target.name}: {name}",
                                 ["analyze-contrast", str(folder), "--json", *extra], ci, _desbs,
                                 [target.name]))
        return folder, target

    k = 0
    for _ in range(4):
        frac = float(rng.uniform(0.05, 0.95))
        one("damaged .ibw", f"truncated to {frac:.0%}",
            lambda p, f=frac: p.write_bytes(p.read_bytes()[:int(f * p.stat().st_size)]), k)
        k += 1
    for _ in range(8):
        seed = int(rng.integers(2**31))
        one("damaged .ibw", f"bit flip (seed {seed})",
            lambda p, s=seed: p.write_bytes(mu.flip_byte(p.read_bytes(), np.random.default_rng(s))[0]), k)
        k += 1
    one("image quality", "no retrace layers",
        lambda p: _relayer(p, lambda L: {n: v for n, v in L.items() if "Retrace" not in n}), k)
    k += 1
    one("image quality", "phase shows one domain",
        lambda p: _relayer(p, lambda L: {n: (np.full_like(v, 40.0) if n.startswith("Phase") else v)
                                         for n, v in L.items()}), k)
    k += 1
    one("image quality", "other shape",
        lambda p: _relayer(p, lambda L: {n: v[:, :96] for n, v in L.items()}), k)
    k += 1
    one("image quality", "NaN phase pixels",
        lambda p: _relayer(p, lambda L: {n: (np.where(np.arange(v.shape[1]) < 3, np.nan, v)
                                             if n == "PhaseTrace" else v) for n, v in L.items()}), k)
    k += 1
    one("image quality", "NaN amplitude pixel",
        lambda p: _relayer(p, lambda L: {n: (np.where(np.arange(v.shape[1]) == 7, np.nan, v)
                                             if n == "AmplitudeRetrace" else v) for n, v in L.items()}), k)
    k += 1
    one("image quality", "layers unlabelled",
        lambda p: _relayer(p, lambda L: {f"layer{i}": v for i, v in enumerate(L.values())}), k)
    k += 1
    # logs of image positions (matched by image_path)
    pos = list(images.positions_um)
    for name, positions, drop_col in (
            ("log: duplicate positions", pos[:5] + [pos[4]] + pos[6:], False),
            ("log: NaN position cell", pos[:5] + [float("nan")] + pos[6:], False),
            ("log: positions in nm", [p * 1e3 for p in pos], False),
            ("log: without position column", pos, True)):
        folder = mu.copy(clean, tmp_path / f"i{k}")
        log = _image_log(folder, images.paths, positions)
        if drop_col:
            rows = mu._log_rows(log)
            mu._write_rows(log, [r[1:] for r in rows])
        outcomes.append(mu.judge("image log", name,
                                 ["analyze-contrast", str(folder), "--log", str(log), "--json"],
                                 ci, _desbs, [log.name, images.paths[5].name]))
        k += 1
    _check(outcomes)
    by = {o.name.split(".ibw: ", 1)[-1]: o for o in outcomes}
    for name in ("no retrace layers", "phase shows one domain", "other shape", "NaN amplitude pixel"):
        assert by[name].verdict in ("correct", "named"), by[name]
    assert by["log: duplicate positions"].verdict == "refused"


def test_trace_only_images_are_not_called_average(images, tmp_path):
    """Images without any retrace layer: the trace D-ESBS is computed and a note says the
    'average' is the trace alone (friction not cancelled); the text output says so too."""
    folder = mu.copy(images.paths[0].parent, tmp_path / "trace")
    for p in sorted(folder.glob("*.ibw")):
        _relayer(p, lambda L: {n: v for n, v in L.items() if "Retrace" not in n})
    rc, out, err, tb = mu.run_cli(["analyze-contrast", str(folder), "--json"])
    assert rc == 0 and tb is None, err
    d = json.loads(out)
    assert "retrace" not in d["d_esbs_um"]
    assert any("average' is the trace alone" in n for n in d["notes"])
    rc, out, err, tb = mu.run_cli(["analyze-contrast", str(folder)])
    assert rc == 0 and "average (trace only)" in out
