"""Headless Chromium for the report tests: load a page from a file, return its DOM after the
scripts ran and every console message, and take screenshots. Standard library only."""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", "--mute-audio", "--disable-dev-shm-usage")

#: a console message as Chromium logs it with --enable-logging=stderr (old and new formats)
CONSOLE = re.compile(r":CONSOLE[:(]?\d*\)?\] \"(?P<msg>.*)\", source: (?P<src>.*)$")


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


@dataclass
class Page:
    dom: str
    console: list[str]
    stderr: str


def _run(exe: str, profile: Path, args: list[str], timeout: float = 180.0) -> subprocess.CompletedProcess:
    profile.mkdir(parents=True, exist_ok=True)
    return subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def load(exe: str, html: Path, profile: Path) -> Page:
    """The DOM after the page's load handlers ran (``--dump-dom``) and the console messages."""
    url = html.resolve().as_uri()
    r = _run(exe, profile, ["--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000", "--dump-dom", url])
    if r.returncode != 0 or "<html" not in r.stdout:
        raise RuntimeError(f"chromium failed (exit {r.returncode}): {r.stderr[-2000:]}")
    console = [m.group("msg") + " @ " + m.group("src") for m in map(CONSOLE.search, r.stderr.splitlines()) if m]
    return Page(r.stdout, console, r.stderr)


def screenshot(exe: str, html: Path, png: Path, profile: Path, *, width: int = 1280, height: int = 900) -> Path:
    r = _run(exe, profile, [f"--window-size={width},{height}", "--virtual-time-budget=10000",
                            f"--screenshot={png}", html.resolve().as_uri()])
    if r.returncode != 0 or not png.is_file():
        raise RuntimeError(f"chromium screenshot failed (exit {r.returncode}): {r.stderr[-2000:]}")
    return png
