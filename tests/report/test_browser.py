"""The report in a real browser (headless Chromium): it loads with no console message, every
figure decodes, the D-NS it shows is analyze-sweep's JSON value, and nothing comes from the network."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from . import browser
from .conftest import keep_screenshot, run_cli


def _cell(dom: str, key: str, load: int) -> tuple[float, str]:
    m = re.search(rf'<td class="v" data-key="{key}" data-load="{load}" data-value="([^"]+)"[^>]*>\s*'
                  rf'<span class="main">([^<]*)</span>', dom)
    assert m, f"no value cell {key} for load {load}"
    return float(m.group(1)), m.group(2)


def _check_page(exe: str, html: Path, tmp_path: Path) -> str:
    page = browser.load(exe, html, tmp_path / "profile")
    assert page.console == [], page.console  # the page logs nothing: no error, no failed resource
    n_img = len(re.findall(r"<img\b", html.read_text(encoding="utf-8")))
    assert n_img >= 2
    body = re.search(r"<body([^>]*)>", page.dom).group(1)
    assert f'data-images-total="{n_img}"' in body and 'data-images-failed="0"' in body, body
    assert page.dom.count('data-decoded="yes"') == n_img and 'data-decoded="no"' not in page.dom
    return page.dom


def _self_contained(html: Path) -> None:
    text = html.read_text(encoding="utf-8")
    refs = re.findall(r'\b(?:src|href)="([^"]*)"', text)
    assert refs and all(r.startswith(("data:image/png;base64,", "#")) for r in refs), \
        [r[:40] for r in refs if not r.startswith(("data:", "#"))]
    assert "http://" not in text and "https://" not in text and "@import" not in text


def _shots(exe: str, html: Path, tmp_path: Path, name: str) -> None:
    for suffix, height in (("top", 900), ("full", 7000)):
        png = browser.screenshot(exe, html, tmp_path / f"{name}-{suffix}.png", tmp_path / "profile",
                                 height=height)
        assert png.stat().st_size > 20_000  # a rendered page, not a blank one
        keep_screenshot(png)


def test_virtual_run_report_in_browser(virtual_run, chromium, capsys, tmp_path):
    html = virtual_run["report"]
    assert html == virtual_run["run"] / "report.html" and html.is_file()
    _self_contained(html)
    dom = _check_page(chromium, html, tmp_path)
    for k, folder in enumerate(sorted(virtual_run["run"].glob("L*nN"), key=lambda p: int(p.name[1:-2]))):
        rc, out, err = run_cli(capsys, ["analyze-sweep", folder, "--json"])
        assert rc == 0, err
        expected = json.loads(out)["d_ns_um"]
        value, text = _cell(dom, "d_ns_um", k)
        assert value == expected and text == f"{expected:.2f}"
    _shots(chromium, html, tmp_path, "report-virtual")


def test_sample_sweep_report_in_browser(real_dir, chromium, capsys, tmp_path):
    out_html = tmp_path / "sample-report.html"
    rc, out, err = run_cli(capsys, ["report", real_dir, "--out", out_html, "--json"])
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["report"] == str(out_html) and summary["layout"] == "sweep"
    _self_contained(out_html)
    dom = _check_page(chromium, out_html, tmp_path)
    rc, out, err = run_cli(capsys, ["analyze-sweep", real_dir, "--json"])
    expected = json.loads(out)["d_ns_um"]
    value, text = _cell(dom, "d_ns_um", 0)
    assert value == expected and text == f"{expected:.2f}"
    # the sample has no PFM images: the page says so instead of showing a D-ESBS
    assert "no PFM images" in dom
    _shots(chromium, out_html, tmp_path, "report-sample")


def test_browser_check_can_fail(virtual_run, chromium, tmp_path):
    """A figure that does not decode and a script error are caught by the checks above."""
    text = virtual_run["report"].read_text(encoding="utf-8")
    broken = re.sub(r'src="data:image/png;base64,[A-Za-z0-9+/]{40}', 'src="data:image/png;base64,AAAA', text, count=1)
    broken = broken.replace("</body>", "<script>nosuchfunction();</script></body>")
    bad = tmp_path / "broken.html"
    bad.write_text(broken, encoding="utf-8")
    page = browser.load(chromium, bad, tmp_path / "profile")
    assert 'data-images-failed="1"' in page.dom and 'data-decoded="no"' in page.dom
    assert any("nosuchfunction" in m for m in page.console)
    with pytest.raises(AssertionError):
        _check_page(chromium, bad, tmp_path)
