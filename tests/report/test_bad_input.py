"""Bad input: one error line and no file when nothing can be analysed; otherwise a report whose
warnings name what failed. The report file is written atomically."""

from __future__ import annotations

import errno
import os
import shutil

import pytest

from nullspot.report import ReportWriteError
from nullspot.atomic import write_atomic

from .conftest import run_cli


def _one_error(rc: int, err: str, *words: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc != 0 and len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])


def _no_output(folder) -> None:
    assert not [p.name for p in folder.iterdir() if p.suffix in (".html", ".tmp") or p.name.startswith(".")]


def _copy_load(virtual_run, dest):
    src = virtual_run["run"] / "L500nN"
    shutil.copytree(src, dest)
    return dest


@pytest.mark.parametrize("case", ["empty", "no tunes", "missing", "a file"])
def test_nothing_to_analyse(tmp_path, capsys, case):
    path = tmp_path / "in"
    if case != "missing":
        if case == "a file":
            path.write_text("x")
        else:
            path.mkdir()
            if case == "no tunes":
                (path / "README.md").write_text("notes only")
    out = tmp_path / "outdir"
    out.mkdir()
    rc, _, err = run_cli(capsys, ["report", path, "--out", out / "r.html", "--no-fit"])
    _one_error(rc, err, str(path))
    _no_output(out)


def test_unreadable_tunes_are_skipped_and_named(virtual_run, tmp_path, capsys):
    sweep = _copy_load(virtual_run, tmp_path / "sweep")
    bad = sorted(sweep.glob("Tune*.txt"))[3]
    bad.write_bytes(b"\x00\xffnot a tune at all\r")
    out = tmp_path / "r.html"
    rc, _, err = run_cli(capsys, ["report", sweep, "--out", out, "--no-fit", "--quiet"])
    assert rc == 0, err
    html = out.read_text(encoding="utf-8")
    warn = html.split('id="warnings"', 1)[1].split('id="provenance"', 1)[0]
    assert "kind-skipped-file" in warn and bad.name in warn


def test_all_tunes_unreadable_and_no_images(virtual_run, tmp_path, capsys):
    sweep = _copy_load(virtual_run, tmp_path / "sweep")
    for p in sweep.glob("*.ibw"):
        p.unlink()
    for p in sweep.glob("Tune*.txt"):
        p.write_text("garbage\n")
    rc, _, err = run_cli(capsys, ["report", sweep, "--out", tmp_path / "r.html", "--no-fit"])
    _one_error(rc, err, "could be analysed", "Tune_")
    _no_output(tmp_path)


def test_one_failed_load_still_gives_a_report(virtual_run, tmp_path, capsys):
    run = tmp_path / "run"
    _copy_load(virtual_run, run / "L500nN")
    broken = _copy_load(virtual_run, run / "L900nN")
    for p in broken.glob("*"):
        p.unlink()
    (broken / "Tune_LaserSweep_X000_DCp0p000V_L900nN_0000.txt").write_text("garbage\n")
    out = tmp_path / "r.html"
    rc, text, err = run_cli(capsys, ["report", run, "--out", out, "--no-fit", "--quiet"])
    assert rc == 0, err
    assert text.startswith(f"wrote {out} (2 loads") and "500 nN: D-NS" in text and "900 nN: D-NS —" in text
    html = out.read_text(encoding="utf-8")
    warn = html.split('id="warnings"', 1)[1]
    assert "kind-analysis-failed" in warn and "900 nN" in warn
    assert "the fit was switched off" in html and "fit-sweep switched off" in html


@pytest.mark.parametrize("target, words", [
    ("folder", ["--out", "is a folder"]), ("missing/r.html", ["--out", "does not exist"]),
    ("r.txt", ["--out", ".html"]),
])
def test_bad_out(virtual_run, tmp_path, capsys, target, words):
    (tmp_path / "folder").mkdir()
    rc, _, err = run_cli(capsys, ["report", virtual_run["run"], "--out", tmp_path / target, "--no-fit"])
    _one_error(rc, err, *words)


def test_bad_options(virtual_run, tmp_path, capsys):
    rc, _, err = run_cli(capsys, ["report", virtual_run["run"], "--out", tmp_path / "r.html", "--detection", "x"])
    _one_error(rc, err, "--detection")
    rc, _, err = run_cli(capsys, ["report", virtual_run["run"], "--out", tmp_path / "r.html", "--spot-um", "nan"])
    _one_error(rc, err, "--spot-um")
    _no_output(tmp_path)
    # the kit's rules (one home) name the valid values / range and what was typed
    rc, _, err = run_cli(capsys, ["report", virtual_run["run"], "--out", tmp_path / "r.html", "--detection", "tip"])
    _one_error(rc, err, "--detection must be one of displacement, slope", "'tip'")
    for bad, shown in (("0", "0"), ("-2", "-2"), ("2e4", "20000")):
        rc, _, err = run_cli(capsys, ["report", virtual_run["run"], "--out", tmp_path / "r.html", "--spot-um", bad])
        _one_error(rc, err, "--spot-um must", "µm", f"'{shown}'")
    _no_output(tmp_path)


def test_atomic_write_leaves_no_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "report.html"
    target.write_text("previous report")

    def full_disk(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(ReportWriteError, match="No space left"):
        write_atomic(target, b"<html>new</html>")
    assert target.read_text() == "previous report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]
    monkeypatch.undo()
    write_atomic(target, b"<html>new</html>")
    assert target.read_bytes() == b"<html>new</html>"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]
    assert oct(target.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def test_images_without_tunes_give_the_d_esbs(virtual_run, tmp_path, capsys):
    sweep = _copy_load(virtual_run, tmp_path / "sweep")
    for p in sweep.glob("Tune*.txt"):
        p.unlink()
    out = tmp_path / "r.html"
    rc, text, err = run_cli(capsys, ["report", sweep, "--out", out, "--quiet", "--json"])
    assert rc == 0, err
    import json

    row = json.loads(text)["loads"][0]
    assert row["d_ns_um"] is None and row["d_esbs_average_um"] is not None
    assert "No tunes were analysed" in out.read_text(encoding="utf-8")


@pytest.mark.parametrize("text, detection, rows", [
    ('{"detection": "slope", "per_load": [{"load_nN": 500, "ns_um": 27.5, "f_cr_hz": 6.1e5}]}', "slope", 1),
    ('{"detection": "tip"}', "displacement", 0),
    ('["not", "an", "object"]', "displacement", 0),
    ("{half a file", "displacement", 0),
])
def test_truth_json_read_once_for_detection_and_provenance(tmp_path, text, detection, rows):
    """The run's truth.json gives the detection (when --detection is not given) and the provenance
    table from one read; a malformed one is ignored (displacement, no table), never a traceback."""
    from nullspot.report import build

    (tmp_path / "truth.json").write_text(text)
    doc = build._truth_doc(tmp_path)
    assert build.detection_of(doc) == detection and len(build._truth(doc)) == rows
    assert build._truth_doc(tmp_path / "nowhere") == {}
