"""The report as one self-contained HTML page (Jinja2 template, figures as data URIs)."""

from __future__ import annotations

from pathlib import Path

from ..atomic import write_atomic
from .build import Report

__all__ = ["render_report", "write_report"]


def render_report(report: Report) -> str:
    """HTML text of ``report`` (no external resource: styles, script and images are inline)."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("nullspot.report", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]),
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    return env.get_template("report.html.j2").render(r=report)


def write_report(report: Report, out: str | Path) -> Path:
    """Render ``report`` and write it to ``out`` atomically."""
    return write_atomic(out, render_report(report).encode("utf-8"))
