"""What the report says, checked against the analyses' own JSON and the files (no browser)."""

from __future__ import annotations

import json
import math
import re

import pytest

from nullspot.experiment import read_tune

Z95 = 1.959963984540054


@pytest.fixture(scope="module")
def page(virtual_run) -> str:
    return virtual_run["report"].read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def series(virtual_run):
    """analyze-load of the run: its JSON (as ``analyze-load --json`` prints it) and the objects."""
    from nullspot.experiment import analyze_load
    from nullspot.cli_kit import json_clean

    obj = analyze_load(virtual_run["run"])
    return json.loads(json.dumps(json_clean(obj.to_dict()))), obj


def _values(html: str, key: str) -> list[float | None]:
    cells = re.findall(rf'<td class="v" data-key="{key}" data-load="(\d+)"( data-value="([^"]+)")?', html)
    return [float(v) if v else None for _, _, v in cells]


def _folders(run):
    return sorted(run.glob("L*nN"), key=lambda p: int(p.name[1:-2]))


def test_answer_matches_the_analyses(page, series):
    series = series[0]
    dns, avg = _values(page, "d_ns_um"), _values(page, "d_esbs_average_um")
    trace, retrace = _values(page, "d_esbs_trace_um"), _values(page, "d_esbs_retrace_um")
    fcr, sep = _values(page, "f_cr_hz"), _values(page, "separation_um")
    off, grad = _values(page, "recommend_off_resonance_um"), _values(page, "gradient_pm_per_um")
    for k, row in enumerate(series["loads"]):
        assert dns[k] == row["d_ns_um"]
        e = row["d_esbs_um"]
        assert (trace[k], retrace[k], avg[k]) == (e["trace"], e["retrace"], e["average"])
        assert fcr[k] == row["f_cr_hz"]
        assert sep[k] == pytest.approx(e["average"] - row["d_ns_um"], abs=1e-12)
        assert off[k] == e["average"]  # the off-resonance rule: the average D-ESBS
        assert grad[k] == row["gradient_pm_per_um"]
    # every value cell of a position is shown to 0.01 µm
    for m in re.finditer(r'data-key="(d_ns_um|d_esbs_\w+_um|separation_um)"[^>]*>\s*<span class="main">([^<]+)<', page):
        assert re.fullmatch(r"[+-]?\d+\.\d\d", m.group(2)), m.group(0)


def test_separation_interval_combines_both(page, series):
    """The separation's 95 % interval is ±1.96 √(σ_NS² + σ_ESBS²), σ from each 95 % interval."""
    row = series[0]["loads"][0]
    s_ns = (row["d_ns_ci_um"][1] - row["d_ns_ci_um"][0]) / (2 * Z95)
    e = row["d_esbs_um"]["average_ci_um"]
    s_es = (e[1] - e[0]) / (2 * Z95)
    sep = row["d_esbs_um"]["average"] - row["d_ns_um"]
    half = Z95 * math.hypot(s_ns, s_es)
    m = re.search(r'data-key="separation_um" data-load="0"[^>]*>\s*<span class="main">[^<]*</span>.*?'
                  r'<span class="ci">\[([^,]+), ([^\]]+)\]</span>', page, re.S)
    assert float(m.group(1)) == pytest.approx(sep - half, abs=0.006)
    assert float(m.group(2)) == pytest.approx(sep + half, abs=0.006)


def test_resonance_recommendation_is_the_largest_resolved_peak(page, series):
    rec = _values(page, "recommend_resonance_um")
    for k, sweep in enumerate(series[1].sweeps):
        br = sweep.branches
        amp = br["resonant_amplitude"].values.copy()
        amp[~br["resonance_valid"].values] = -1
        assert rec[k] == float(br["position"].values[amp.argmax()])


def test_per_position_table_and_tune_selector(virtual_run, page):
    run = virtual_run["run"]
    for folder in _folders(run):
        tunes = sorted(folder.glob("Tune*.txt"))
        label = f"{int(folder.name[1:-2])} nN"
        sec = page.split(f"<h3>{label}</h3>", 1)[1].split("</figure>", 1)[0]
        rows = re.findall(r'<tr data-pos="(\d+)"', sec)
        imgs = re.findall(r'<img data-pos="(\d+)"', sec)
        assert len(rows) == len(tunes) == len(imgs)
        assert sum(' hidden' in t for t in re.findall(r"<img data-pos[^>]*>", sec)) == len(tunes) - 1
        inv = read_tune(tunes[0]).attrs["note"]["InvOLS"]  # the note's InvOLS, in nm/V
        assert f"<td>{inv * 1e9:.1f}</td>" in sec


def test_warnings_and_provenance(virtual_run, page):
    run = virtual_run["run"]
    warn = page.split('id="warnings"', 1)[1].split('id="provenance"', 1)[0]
    # the retrace D-ESBS of both loads lies beyond the last position (32 µm): listed as extrapolated
    assert warn.count("kind-extrapolated") >= 2 and "D-ESBS retrace" in warn
    prov = page.split('id="provenance"', 1)[1]
    files = [p for p in run.rglob("*") if p.is_file() and p.name != "report.html"]
    listed = re.findall(r'<tr><td class="l"><code>([^<]+)</code></td><td>([^<]+)</td>', prov)
    assert sorted(n for n, _ in listed) == sorted(str(p.relative_to(run)) for p in files)
    assert "nullspot acquire" in prov or "pytest" in prov  # the command line that made it
    assert "length_um = 225" in prov  # probe parameters (Multi75E-G, Table S1)
    assert re.search(r"<dt>nullspot</dt><dd>\d+\.\d+", prov)


def test_report_reads_each_tune_once(virtual_run, file_reads, tmp_path):
    """The per-position InvOLS comes from the tunes the analyses read (their notes), not from
    reading every tune file a second time."""
    import nullspot.experiment as ex
    from nullspot.experiment.io import files
    from nullspot.report.cli import write_run_report

    file_reads(files, "read_tune")
    reads = file_reads(ex, "read_tune")
    write_run_report(virtual_run["run"], tmp_path / "again.html", fit=False, command="test")
    tunes = sorted(virtual_run["run"].rglob("Tune*.txt"))
    assert tunes and {q.name: reads[q.name] for q in tunes} == {q.name: 1 for q in tunes}
    page = (tmp_path / "again.html").read_text(encoding="utf-8")
    inv = read_tune(tunes[-1]).attrs["note"]["InvOLS"]
    assert f"<td>{inv * 1e9:.1f}</td>" in page
