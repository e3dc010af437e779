"""Readers/writers: Igor text round trip (CR/LF/CRLF), notes, malformed files, logs, .ibw."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nullspot.errors import NullspotError
from nullspot.experiment import io
from nullspot.experiment.errors import DataFormatError, DataWarning

F = np.linspace(250e3, 450e3, 50)
A = 1e-3 / (1 + ((F - 358e3) / 2e3) ** 2) + 1e-4
P = np.linspace(170.0, -80.0, 50)
NOTE = {"ScanSize": 3e-05, "ScanPoints": 256, "YPgain": -math.inf, "OldScanSize": math.nan,
        "InvOLS": 5.6551e-07, "ImagingMode": 3, "Label": "PPLN 1000nN_0Deg"}


def _good(tmp_path, eol="\r", name="Tune_T_X1000_L1000nN_0001.txt"):
    return io.write_tune(tmp_path / name, F, A, P, note=NOTE, line_ending=eol)


@pytest.mark.parametrize("eol", ["\r", "\n", "\r\n"])
def test_tune_round_trip_all_line_endings(tmp_path, eol):
    p = _good(tmp_path, eol)
    ds = io.read_tune(p)
    np.testing.assert_array_equal(ds["frequency"].values, F)  # repr precision: exact
    np.testing.assert_array_equal(ds["amplitude"].values, A)
    np.testing.assert_array_equal(ds["phase"].values, P)
    note = ds.attrs["note"]
    assert note["ScanPoints"] == 256 and isinstance(note["ScanPoints"], int)
    assert note["InvOLS"] == 5.6551e-07 and note["YPgain"] == -math.inf
    assert math.isnan(note["OldScanSize"]) and note["Label"] == "PPLN 1000nN_0Deg"
    # write what was read: identical bytes
    p2 = io.write_tune(tmp_path / "again.txt", ds, line_ending=eol)
    assert p2.read_bytes() == p.read_bytes()


def test_note_parse_and_format_inverse():
    txt = io.format_note(NOTE)
    back = io.parse_note(txt)
    assert back.keys() == NOTE.keys()
    for k, v in NOTE.items():
        assert (math.isnan(v) and math.isnan(back[k])) if isinstance(v, float) and math.isnan(v) else back[k] == v


def test_columns_any_order_and_subset_descending(tmp_path):
    lines = ["IGOR", "WAVES\tAmp\tFrequency", "BEGIN"]
    lines += [f"\t{float(a)!r}\t{float(f)!r}" for a, f in zip(A[::-1], F[::-1])]
    lines += ["END", 'X SetScale y 10,-10,"V", Amp']
    p = tmp_path / "t.txt"
    p.write_text("\n".join(lines) + "\n")
    ds = io.read_tune(p)
    assert "phase" not in ds and ds["amplitude"].attrs["units"] == "V"
    np.testing.assert_array_equal(ds["frequency"].values, F)  # returned ascending
    np.testing.assert_array_equal(ds["amplitude"].values, A)


def _lines(tmp_path):
    return _good(tmp_path, "\n").read_text().split("\n")


@pytest.mark.parametrize("case,line", [
    ("empty", None), ("no_igor", 1), ("no_begin", 3), ("no_end", None), ("ragged", 5),
    ("nonnumeric", 6), ("duplicate", 5), ("nonmonotonic", 8),
])
def test_malformed_tunes_name_file_and_line(tmp_path, case, line):
    L = _lines(tmp_path)
    i0 = L.index("BEGIN") + 1
    if case == "empty":
        L = [""]
    elif case == "no_igor":
        L = L[1:]
    elif case == "no_begin":
        L = [x for x in L if x != "BEGIN"]
    elif case == "no_end":
        L = [x for x in L if x != "END" and not x.startswith("X ")]
    elif case == "ragged":
        L[i0 + 1] = L[i0 + 1] + "\t1.0"
    elif case == "nonnumeric":
        L[i0 + 2] = L[i0 + 2].replace("\t", "\tabc", 1)
    elif case == "duplicate":
        L[i0 + 1] = L[i0]
    elif case == "nonmonotonic":
        L[i0 + 4], L[i0 + 3] = L[i0 + 3], L[i0 + 4]
    p = tmp_path / "bad_tune.txt"
    p.write_text("\n".join(L))
    with pytest.raises(DataFormatError) as ei:
        io.read_tune(p)
    msg = str(ei.value)
    assert "bad_tune.txt" in msg
    if line is not None:
        assert f"line {line}" in msg, msg


def test_broken_x_line_only_warns(tmp_path):
    p = _good(tmp_path)
    raw = p.read_bytes() + b'X Note Amp, "unterminated\r'
    p.write_bytes(raw)
    with pytest.warns(DataWarning):
        ds = io.read_tune(p)
    assert ds.sizes["frequency"] == F.size


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_tunes_raise_only_package_errors(tmp_path, data):
    raw = bytearray(_good(tmp_path, data.draw(st.sampled_from(["\r", "\n", "\r\n"]))).read_bytes())
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["delete", "insert", "replace", "truncate", "dupline"]))
        if not raw:
            break
        i = data.draw(st.integers(0, len(raw) - 1))
        if op == "delete":
            del raw[i:i + data.draw(st.integers(1, 40))]
        elif op == "insert":
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=8))
        elif op == "replace":
            raw[i] = data.draw(st.integers(0, 255))
        elif op == "truncate":
            del raw[i:]
        else:
            j = raw.find(b"\r", i)
            raw[i:i] = raw[max(0, i - 30):i] if j < 0 else raw[i:j + 1]
    p = tmp_path / "mut.txt"
    p.write_bytes(bytes(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        try:
            ds = io.read_tune(p)
        except NullspotError:
            return
    f = ds["frequency"].values
    assert np.all(np.isfinite(f)) and (f.size < 2 or np.all(np.diff(f) > 0))


def test_log_reader_and_malformed_logs(tmp_path):
    rows = [{"position_x_um": i, "load_nN": 1000, "invols_m_per_V": 5e-7, "image_path": f"C:\\x\\I{i}.ibw"}
            for i in range(3)]
    p = io.write_log(tmp_path / "log.csv", rows)
    df = io.read_log(p)
    assert list(df["position_x_um"]) == [0.0, 1.0, 2.0] and df["load_nN"].iloc[2] == 1000
    bad = tmp_path / "bad_log.csv"
    txt = p.read_text().splitlines()
    bad.write_text("\n".join(txt[:2] + [txt[2].replace("1,", "one,", 1)] + txt[3:]))
    with pytest.raises(DataFormatError, match=r"bad_log.csv, line 3"):
        io.read_log(bad)
    bad.write_text("\n".join(txt[:2] + [txt[2] + ",extra"]))
    with pytest.raises(DataFormatError, match="line 3"):
        io.read_log(bad)
    bad.write_text("")
    with pytest.raises(DataFormatError, match="empty"):
        io.read_log(bad)


def test_load_tunes_positions_and_skips(tmp_path):
    for k in range(4):
        io.write_tune(tmp_path / f"Tune_S_X{k * 1000}_L500nN_{k:04d}.txt", F, A, P)
    (tmp_path / "Tune_S_X9000_L500nN_0009.txt").write_text("garbage")
    with pytest.warns(DataWarning):
        sf = io.load_tunes([tmp_path])
    assert list(sf.positions_um) == [0, 1, 2, 3] and sf.position_source == "file name"
    assert len(sf.skipped) == 1 and "Tune_S_X9000" in sf.skipped[0]["file"]
    assert np.all(sf.loads_nn == 500)
    # a log that disagrees with the names (other positions, fewer rows) is refused, naming
    # both; when the log is chosen, files without a row are skipped, named
    io.write_log(tmp_path / "LaserSweep_log.csv", [{"position_x_um": 10 + k} for k in range(2)])
    with pytest.raises(DataFormatError, match=r"Tune_S_X0_L500nN_0000.txt says X = 0 µm, "
                                              r"LaserSweep_log.csv row 0 \(line 2\) says 10 µm"):
        io.load_tunes([tmp_path])
    with pytest.warns(DataWarning):
        sf = io.load_tunes([tmp_path], positions_from="log")
    assert list(sf.positions_um) == [10, 11] and sf.position_source == "log"
    assert any("no row in the log" in s["reason"] for s in sf.skipped)
    sf = io.load_tunes(sorted(tmp_path.glob("Tune_S_X[0-3]*")), positions_um=[5, 6, 7, 8])
    assert list(sf.positions_um) == [5, 6, 7, 8]
    with pytest.raises(DataFormatError, match="explicit positions"):
        io.load_tunes([tmp_path / "Tune_S_X0_L500nN_0000.txt"], positions_um=[1, 2])
    with pytest.raises(DataFormatError, match="two tunes at position"):
        io.load_tunes(sorted(tmp_path.glob("Tune_S_X[0-3]*")), positions_um=[1, 1, 2, 3])


def test_ibw_round_trip_and_malformed(tmp_path):
    pytest.importorskip("igorwriter")
    pytest.importorskip("igor2")
    rng = np.random.default_rng(0)
    layers = {n: rng.random((8, 16)) for n in ("HeightTrace", "AmplitudeTrace", "PhaseRetrace")}
    p = io.write_ibw(tmp_path / "img.ibw", layers, scan_size_m=5e-6, note={"InvOLS": 5e-7})
    ds = io.read_ibw(p)
    assert ds.attrs["labels"] == list(layers)
    assert ds.attrs["scan_size_m"] == 5e-6 and ds.attrs["note"]["InvOLS"] == 5e-7
    for n, a in layers.items():
        np.testing.assert_allclose(ds[n].values, a, rtol=1e-6)  # float32 storage
    assert ds["AmplitudeTrace"].dims == ("y", "x") and ds.sizes["x"] == 16
    raw = p.read_bytes()
    for cut in (0, 10, 100, len(raw) // 2):
        q = tmp_path / f"cut{cut}.ibw"
        q.write_bytes(raw[:cut])
        with pytest.raises(DataFormatError, match=q.name):
            io.read_ibw(q)


def test_names():
    assert io.position_from_name("Tune_LaserSweep_X25000_DCp0p000V_L1000nN_0025.txt") == 25.0
    assert io.index_from_name("Tune_LaserSweep_X25000_DCp0p000V_L1000nN_0025.txt") == 25
    assert io.load_from_name("Tune_LaserSweep_X25000_DCp0p000V_L1000nN_0025.txt") == 1000.0
    assert io.position_from_name("Tune_0025.txt") is None


# ---------------------------------------------------------------- real instrument files


def test_real_tunes_read(real_dir):
    files = sorted(real_dir.glob("Tune_*.txt"))
    assert len(files) == 3
    for f in files:
        ds = io.read_tune(f)
        assert ds.sizes["frequency"] == 992
        assert ds.attrs["columns"] == {"frequency": "Frequency", "amplitude": "Amp", "phase": "Phase"}
        n = ds.attrs["note"]
        assert n["SweepPoints"] == 992 and n["ScanPoints"] == 256 and n["YPgain"] == -math.inf
        assert 4e-7 < n["InvOLS"] < 6e-7
        assert 254e3 < ds["frequency"].values[0] < 255e3 and ds["amplitude"].attrs["units"] == "V"


def test_real_log_matches_tunes(real_dir):
    df = io.read_log(next(real_dir.glob("*log*.csv")))
    assert len(df) == 30 and list(df["position_x_um"][:3]) == [0, 1, 2]
    sf = io.load_tunes([real_dir])
    assert list(sf.positions_um) == [0, 10, 25] and sf.position_source == "log"
    assert not sf.skipped
    # per-position InvOLS from the log agrees with the note's (4 significant digits)
    for t, inv in zip(sf.tunes, sf.invols_m_per_v):
        assert t.attrs["note"]["InvOLS"] == pytest.approx(inv, rel=1e-4)
