"""Fixtures of the report tests: a small virtual run with its report, the real sample, Chromium."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from nullspot.cli import main

from ..experiment.conftest import real_dir  # noqa: F401  (the real sample; skips when absent)
from .browser import find_chromium

#: a small run whose positions bracket the virtual probe's D-NS (≈ 27 µm) and D-ESBS (≈ 31–34 µm)
LOADS = "500,1500"
POSITIONS = "14:34:2"


@pytest.fixture(scope="session")
def chromium() -> str:
    exe = find_chromium()
    if exe is None:
        pytest.skip("chromium not found: install Debian's chromium (apt-get install -y chromium) to run the "
                    "browser tests of the report")
    return exe


def run_cli(capsys, args: list[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture(scope="session")
def virtual_run(tmp_path_factory) -> dict:
    """``acquire --report`` of a 2-load × 10-position virtual run (the report includes fit-sweep)."""
    import contextlib
    import io

    run = tmp_path_factory.mktemp("virtual") / "run"
    buf_out, buf_err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf_out), contextlib.redirect_stderr(buf_err):
        rc = main(["acquire", "--instrument", "virtual", "--loads", LOADS, "--positions", POSITIONS,
                   "--out", str(run), "--quiet", "--report", "--json"])
    assert rc == 0, buf_err.getvalue()
    summary = json.loads(buf_out.getvalue())
    return {"run": run, "summary": summary, "report": Path(summary["report"])}


def keep_screenshot(png: Path) -> None:
    """Copy a screenshot to $NULLSPOT_SCREENSHOT_DIR when it is set (for a person to look at)."""
    dest = os.environ.get("NULLSPOT_SCREENSHOT_DIR")
    if dest:
        Path(dest).mkdir(parents=True, exist_ok=True)
        shutil.copy2(png, Path(dest) / png.name)
