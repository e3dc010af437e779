"""Run report: one self-contained HTML page that answers where the D-NS and D-ESBS sit at every
load, how far apart, how large the error per µm of laser misplacement is, and whether to trust it.

Flow (an edge of the package: it imports the analyses, nothing imports it)::

    adapter  (the one place that calls experiment / instrument: analyze-sweep, analyze-contrast,
              analyze-load, fit-sweep and their figures)
      -> build   (answer per load, figures, per-position table, warnings, provenance)
      -> render  (Jinja2 template templates/report.html.j2 -> HTML, written by nullspot.atomic.write_atomic)
    cli: ``nullspot report PATH --out report.html``; ``nullspot acquire ... --report``
"""

from .._lazy import lazy_exports

# loaded on first use: `nullspot --help` imports report.cli, which must not pull in the builder
_LAZY = {"Report": "build", "build_report": "build", "ReportError": "errors", "ReportWriteError": "errors",
         "render_report": "render", "write_report": "render"}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)

__all__ = ["Report", "ReportError", "ReportWriteError", "build_report", "render_report", "write_report"]
