"""The documentation builds with warnings as errors (every gallery example executed, every public
name documented) — the README's Development command, into a temporary folder. Skipped without
the docs extra (``pip install ".[docs]"``)."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

for _module in ("sphinx", "sphinx_gallery", "myst_parser", "pydata_sphinx_theme"):
    pytest.importorskip(_module, reason='needs the docs extra: pip install ".[docs]"')

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
import public_api  # noqa: E402


@pytest.fixture(scope="module")
def html(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("docs")
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", "-d", str(out / "doctrees"),
                        str(ROOT / "docs"), str(out / "html")], cwd=ROOT, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, (r.stdout + r.stderr)[-5000:]
    return out / "html"


def test_every_public_name_has_an_api_entry(html):
    pages = "".join(p.read_text(encoding="utf-8") for p in (html / "api").glob("*.html"))
    anchors = set(re.findall(r'id="(nullspot[\w.]*)"', pages))
    missing = [p.name for p in public_api.public_names() if p.name not in anchors]
    assert missing == []


def test_every_example_is_a_gallery_page_with_its_number(html):
    for script in (ROOT / "examples").glob("*.py"):
        page = html / "gallery" / f"{script.stem}.html"
        extra = {"fem3d_": "ngsolve", "sem_": "skimage"}.get(script.stem.split("_")[0] + "_")
        if extra and importlib.util.find_spec(extra) is None:
            continue  # left out by docs/conf.py when its extra is missing (present in CI)
        assert page.exists(), script.name
        assert "sphx-glr-script-out" in page.read_text(encoding="utf-8"), f"{script.name} printed nothing"


def test_cli_reference_lists_every_command(html):
    import typer

    from nullspot.cli import app

    text = (html / "cli.html").read_text(encoding="utf-8")
    for name in typer.main.get_command(app).commands:
        assert f"nullspot {name}" in text, name
