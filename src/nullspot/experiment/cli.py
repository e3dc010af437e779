"""CLI commands ``analyze-sweep``, ``analyze-contrast``, ``analyze-load``.

``register(app)`` adds them to a ``typer.Typer``; errors are raised as
:class:`nullspot.errors.NullspotError` subclasses so the main entry point prints one line.
Matplotlib is imported only when ``--png`` is given.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer

from .. import cli_kit as kit
from ..cli_kit import JsonOpt, fmt
from .errors import recorded_data_warnings

__all__ = ["register"]


class PositionSource(str, Enum):
    """Which source wins when the file names' _X<nm>_ and the log's positions disagree."""

    names = "names"
    log = "log"


PositionsFromOpt = typer.Option(
    None, "--positions-from",
    help="when file names (_X<nm>_) and log positions disagree, use names or log "
         "(default: refuse with an error naming both)")


def _report(msgs: list[str], d: dict) -> dict:
    """Data warnings to stderr (one ``warning:`` line each) and into ``d["warnings"]``."""
    for m in msgs:
        typer.echo(f"warning: {m}", err=True)
    d["warnings"] = list(msgs)
    return d


def _source(value: Optional[PositionSource]) -> Optional[str]:
    return None if value is None else value.value


def _positions(text: Optional[str]) -> Optional[list[float]]:
    if text is None:
        return None
    return kit.parse_list(text, "--positions", unit="µm", separators=",;")


def _free_end(value: Optional[float]) -> Optional[float]:
    return None if value is None else kit.check_number(value, "--free-end-um", unit="µm")


def register(app: typer.Typer) -> None:
    """Add the experiment commands to ``app``."""

    @app.command("analyze-sweep")
    def analyze_sweep_cmd(
        paths: List[Path] = typer.Argument(..., help="tune files (Igor text) or folders"),
        log: Optional[Path] = typer.Option(None, "--log", help="laser-sweep log CSV (positions, InvOLS)"),
        positions: Optional[str] = typer.Option(None, "--positions", help="explicit positions in µm, comma-separated, in file order"),
        as_json: JsonOpt = False,
        png: Optional[Path] = typer.Option(None, "--png", help="write the spectrogram figure"),
        out: Optional[Path] = typer.Option(None, "--out", help="write spectrogram + branches to netCDF"),
        metres: bool = typer.Option(False, "--metres", help="amplitude in metres via InvOLS"),
        bootstrap: int = typer.Option(0, "--bootstrap", help="bootstrap resamples for the interval (0: fit covariance)"),
        positions_from: Optional[PositionSource] = PositionsFromOpt,
        free_end: Optional[float] = typer.Option(None, "--free-end-um", help="stage position of the free end, µm: "
                                                 "a zero beyond it is reported as beyond_free_end"),
    ) -> None:
        """Resonance/antiresonance branches of a laser sweep and the D-NS with its interval."""
        from .pipeline import analyze_sweep, to_netcdf

        with recorded_data_warnings() as msgs:
            res = analyze_sweep(paths, log=log, positions_um=_positions(positions),
                                to_metres=metres, bootstrap=bootstrap,
                                positions_from=_source(positions_from), free_end_um=_free_end(free_end))
        if out is not None:
            to_netcdf(res, out)
        if png is not None:
            from .figures import plot_sweep

            plot_sweep(res, png)
        d = _report(msgs, res.to_dict())
        if as_json:
            kit.echo_json(d)
            return
        typer.echo(f"positions: {d['n_positions']} ({min(d['positions_um']):g}–{max(d['positions_um']):g} µm, "
                   f"from {d['position_source']})")
        for p, fr, fa in zip(d["positions_um"], d["resonance_hz"], d["antiresonance_hz"]):
            typer.echo(f"  {p:8.2f} µm  f_res {fmt(fr and fr / 1e3, '.3f'):>9} kHz  "
                       f"f_anti {fmt(fa and fa / 1e3, '.3f'):>9} kHz")
        ci = d["d_ns_ci_um"]
        where = "inside the span" if d["d_ns_inside_span"] else "OUTSIDE the span (extrapolated)"
        typer.echo(f"D-NS: {fmt(d['d_ns_um'])} µm, 95% CI [{fmt(ci and ci[0])}, {fmt(ci and ci[1])}] "
                   f"({d['d_ns_method']}, {where})")
        for n in d["notes"]:
            typer.echo(f"note: {n}")
        for s in d["skipped"]:
            typer.echo(f"skipped {Path(s['file']).name}: {s['reason']}")

    @app.command("analyze-contrast")
    def analyze_contrast_cmd(
        paths: List[Path] = typer.Argument(..., help=".ibw PFM images or folders, or one CSV table of per-domain means"),
        positions: Optional[str] = typer.Option(None, "--positions", help="positions in µm, comma-separated, in file order"),
        log: Optional[Path] = typer.Option(None, "--log", help="sweep log CSV (image_path → position)"),
        as_json: JsonOpt = False,
        png: Optional[Path] = typer.Option(None, "--png", help="write the contrast figure"),
        spot: float = typer.Option(4.0, "--spot-um", help="laser spot 1/e² diameter (µm)"),
        projection: str = typer.Option("axis", "--projection", help="axis (dominant phase axis) or cos (amplitude·cos phase)"),
        positions_from: Optional[PositionSource] = PositionsFromOpt,
        free_end: Optional[float] = typer.Option(None, "--free-end-um", help="stage position of the free end, µm: "
                                                 "a zero beyond it is reported as beyond_free_end"),
    ) -> None:
        """D-ESBS (trace, retrace, average) from domain contrast, with gradient and spot variation."""
        from .pipeline import analyze_contrast

        with recorded_data_warnings() as msgs:
            res, skipped = analyze_contrast(paths, positions_um=_positions(positions), log=log,
                                            spot_um=spot, projection=projection,
                                            positions_from=_source(positions_from), free_end_um=_free_end(free_end))
        if png is not None:
            from .figures import plot_contrast

            plot_contrast(res, png)
        d = res.to_dict()
        d["skipped"] = skipped
        _report(msgs, d)
        if as_json:
            kit.echo_json(d)
            return
        scans = [k for k in ("trace", "retrace") if k in d["d_esbs_um"]]
        for k in ("trace", "retrace", "average"):
            if k in d["d_esbs_um"]:
                ci = d["d_esbs_um"][f"{k}_ci_um"]
                label = k if k != "average" or len(scans) != 1 else f"average ({scans[0]} only)"
                typer.echo(f"D-ESBS {label:8s}: {fmt(d['d_esbs_um'][k])} µm, 95% CI "
                           f"[{fmt(ci and ci[0])}, {fmt(ci and ci[1])}]")
        typer.echo(f"gradient (average): {fmt(d['gradient_pm_per_um'], '+.3f')} pm/µm = "
                   f"{fmt(d['gradient_pct_per_um'], '+.2f')} %/µm; signal {fmt(d['signal_pm'])} pm; "
                   f"variation over a {spot:g} µm spot {fmt(d['spot_variation_pct'], '.1f')} %")
        for n in d["notes"]:
            typer.echo(f"note: {n}")

    @app.command("analyze-load")
    def analyze_load_cmd(
        run_dir: Path = typer.Argument(..., help="run folder with one sub-folder per load"),
        as_json: JsonOpt = False,
        png: Optional[Path] = typer.Option(None, "--png", help="write the load-dependence figure"),
        slope_fraction: float = typer.Option(0.2, "--slope-fraction", help="saturation: slope below this fraction of the steepest"),
        free_end: Optional[float] = typer.Option(None, "--free-end-um", help="stage position of the free end, µm: "
                                                 "a zero beyond it is reported as beyond_free_end"),
    ) -> None:
        """D-NS and D-ESBS versus load, contact resonance versus load with saturation onset."""
        from .load import analyze_load

        with recorded_data_warnings() as msgs:
            series = analyze_load(run_dir, slope_fraction=slope_fraction, free_end_um=_free_end(free_end))
        if png is not None:
            from .figures import plot_load

            plot_load(series, png)
        d = _report(msgs, series.to_dict())
        if as_json:
            kit.echo_json(d)
            return
        for r in d["loads"]:
            e = r.get("d_esbs_um") or {}
            typer.echo(f"{fmt(r['load_nN'], 'g'):>7} nN  f_CR {fmt(r['f_cr_hz'] and r['f_cr_hz'] / 1e3, '.2f')} kHz  "
                       f"D-NS {fmt(r.get('d_ns_um'))} µm  D-ESBS avg {fmt(e.get('average'))} µm")
        s = d["saturation"]
        typer.echo(f"saturation onset: {fmt(s.get('onset_nN'), 'g')} nN ({s.get('note', '')})")
