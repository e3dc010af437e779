"""CLI command ``nullspot report``: ``register(app)`` adds it to a ``typer.Typer``.

Module level imports typer and the CLI kit only; the analyses, matplotlib and Jinja2 load inside
the command.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Optional

import typer

from .. import cli_kit as kit

__all__ = ["register", "write_run_report"]


def _command_line() -> str:
    return "nullspot " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def write_run_report(path: Path, out: Path, *, probe=None, detection: Optional[str] = None,
                     spot_um: float = 4.0, fit: bool = True, command: Optional[str] = None,
                     progress: bool = False):
    """Build the report of ``path`` and write it to ``out`` (checked before the analyses run).
    Returns ``(out, report)``; used by ``report`` and by ``acquire --report``."""
    from .build import build_report
    from .render import write_report

    out = kit.output_path(out, "--out", suffixes=(".html", ".htm"))
    rep = build_report(path, probe=probe, detection=detection, spot_um=spot_um, fit=fit,
                       command=command or _command_line(), exclude=(out,), progress=progress)
    return write_report(rep, out), rep


def _finish_run(run_dir: Path, **kw):
    """``acquire --report``: the run report RUN_DIR/report.html."""
    return write_run_report(run_dir, run_dir / "report.html", **kw)[0]


def register(app: typer.Typer) -> None:
    """Add ``report`` to ``app``, and offer it to ``acquire --report`` as a run finisher."""
    kit.register_run_finisher("report", _finish_run)

    @app.command("report")
    def report_cmd(
        path: Path = typer.Argument(..., help="Run folder (one sub-folder per load, as `acquire` writes) or one "
                                              "sweep folder (tunes + log, optionally PFM images)."),
        out: Path = typer.Option(..., "--out", help="HTML file to write, e.g. report.html."),
        probe: kit.ProbeOpt = None,
        probe_file: kit.ProbeFileOpt = None,
        detection: Optional[str] = typer.Option(None, "--detection", help="displacement | slope, for fit-sweep "
                                                "(default: the run's truth.json, else displacement)."),
        spot_um: float = typer.Option(4.0, "--spot-um", help="Laser spot 1/e² diameter for fit-sweep, µm."),
        fit: bool = typer.Option(True, "--fit/--no-fit", help="Fit the beam model to each load (fit-sweep)."),
        quiet: kit.QuietOpt = False,
        as_json: kit.JsonOpt = False,
    ) -> None:
        """One self-contained HTML page: D-NS, D-ESBS, f_CR per load, figures, warnings, provenance."""
        # --detection, --spot-um and --out are checked as they are parsed (cli_kit.OPTION_RULES)
        pr = kit.select_probe(probe, probe_file)
        written, rep = write_run_report(path, out, probe=pr, detection=detection, spot_um=spot_um, fit=fit,
                                        progress=not quiet and not as_json)
        if as_json:
            kit.echo_json({"report": str(written), **rep.summary})
            return
        typer.echo(f"wrote {written} ({len(rep.loads)} load{'s' if len(rep.loads) != 1 else ''}, "
                   f"{len(rep.warnings)} warning{'s' if len(rep.warnings) != 1 else ''}, {rep.build_seconds:.1f} s)")
        for row in rep.summary["loads"]:
            typer.echo(f"  {row['label']}: D-NS {kit.fmt(row.get('d_ns_um'), '.2f')} µm, "
                       f"D-ESBS average {kit.fmt(row.get('d_esbs_average_um'), '.2f')} µm")
