"""``nullspot sem-measure``: probe geometry from SEM images → probe TOML (+ overlay PNG, STL).

Wire it into the main app with ``nullspot.sem.cli.register(app)``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Optional

import typer

from .. import cli_kit as kit


def _parse_xy(text: Optional[str], option: str) -> Optional[tuple[float, float]]:
    if text is None:
        return None
    x, y = kit.parse_list(text, option, unit="pixels", count=2, metavar="X,Y", example="512.5,300")
    return x, y


def _fmt(m, spec=".2f") -> str:
    if m is None:
        return "—"
    if isinstance(m.error, float) and math.isnan(m.error):
        return f"{m.value:{spec}} µm (not measured)"
    return format(m, spec)


def run_sem_measure(
    top: Path, side: Optional[Path] = None, *, scale_um_per_px: Optional[float] = None,
    side_scale_um_per_px: Optional[float] = None, base_probe: str = "multi75e-g",
    probe_file: Optional[Path] = None, tilt_deg: Optional[float] = None, as_json: bool = False,
    png: Optional[Path] = None, out: Optional[Path] = None, stl: Optional[Path] = None,
    apex_px: Optional[str] = None,
) -> dict:
    """The command's work (also callable from Python); returns the JSON document."""
    from ..probe import dump_probe
    from .errors import require_sem_extra

    apex = _parse_xy(apex_px, "--apex-px")
    require_sem_extra("tifffile", "skimage", *(("trimesh",) if stl is not None else ()))
    from .images import load_image
    from .probe_geometry import combine
    from .side_view import measure_side_view
    from .top_view import measure_top_view

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        base = kit.select_probe(None if probe_file is not None else base_probe, probe_file, option="--base-probe")
        top_img = load_image(top, scale_um_per_px)
        tv = measure_top_view(top_img, apex_px=apex)
        side_img = sv = None
        if side is not None:
            side_img = load_image(side, side_scale_um_per_px if side_scale_um_per_px is not None else scale_um_per_px)
            sv = measure_side_view(side_img)
        geom = combine(tv, sv, base_probe=base, tilt_deg=tilt_deg)
        probe = geom.to_probe(name=f"sem:{Path(top).stem}")
        out_path = Path(out) if out is not None else Path(top).with_suffix(".probe.toml")
        header = (f"# probe geometry measured by `nullspot sem-measure` from {Path(top).name}"
                  + (f" and {Path(side).name}" if side else "") + "\n"
                  + f"# spring constant, free resonance, tip mass, damping: {geom.sources['spring_constant']}\n"
                  + "".join(f"# {k}: {v}\n" for k, v in geom.sources.items() if k not in ("spring_constant", "free_resonance/mass")))
        doc = geom.as_dict()
        doc["probe_file"] = str(out_path)
        doc["probe"] = probe.to_lab_units()
        mesh = None
        if stl is not None:
            from .mesh import mesh_summary, shape_from_geometry, surface_mesh

            mesh = surface_mesh(shape_from_geometry(geom))
            doc["stl"] = dict(path=str(stl), units="um", **mesh_summary(mesh))
        summary = (f"L {_fmt(geom.length)}   w {_fmt(geom.width)}   Δx {_fmt(geom.tip_setback)}   "
                   f"H {_fmt(geom.tip_height)}   tilt {geom.tilt_deg:.1f}° ({'given' if tilt_deg is not None else 'base probe'})")
        # every measurement succeeded: only now write the outputs, each atomically
        from ..atomic import write_with

        if mesh is not None:
            from .mesh import write_stl

            write_with(stl, lambda tmp: write_stl(mesh, tmp), option="--stl")
        if png is not None:
            from .overlay import write_overlay

            write_with(png, lambda tmp: write_overlay(tmp, top_img, tv, side_img, sv, summary=summary), option="--png")
            doc["overlay_png"] = str(png)
        write_with(out_path, lambda tmp: tmp.write_text(header + dump_probe(probe), encoding="utf-8"), option="--out")
    doc["warnings"] = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    for msg in doc["warnings"]:
        typer.echo(f"warning: {msg}", err=True)
    if as_json:
        kit.echo_json(doc, indent=2, ensure_ascii=False)
    else:
        lines = [
            f"SEM probe geometry ({Path(top).name}{', ' + Path(side).name if side else ''}):",
            f"  length L          {_fmt(geom.length)}   [{geom.sources['length']}]",
            f"  width w           {_fmt(geom.width)}   [{geom.sources['width']}]",
            f"  tip setback Δx    {_fmt(geom.tip_setback)}   [{geom.sources['tip_setback']}]",
            f"  tip height H      {_fmt(geom.tip_height)}   [{geom.sources['tip_height']}]",
        ]
        if geom.thickness is not None:
            lines.append(f"  thickness t       {_fmt(geom.thickness)}   [side view]")
        if geom.tip_half_angle is not None:
            lines.append(f"  tip half-angle    {_fmt(geom.tip_half_angle, '.1f')}   [side view]")
        lines += [
            f"  end shape         {tv.end_shape} (end width {_fmt(tv.end_width)}, taper {_fmt(tv.end_taper_length)})",
            f"  tilt φ            {geom.tilt_deg:.2f}°   [{geom.sources['tilt']}]",
            f"  k, f_free, mass   {geom.sources['spring_constant']}",
            f"  scale             {tv.scale_um_per_px:.5g} µm/px ({tv.scale_source})",
            f"probe file: {out_path}",
        ]
        if png is not None:
            lines.append(f"overlay:    {png}")
        if stl is not None:
            lines.append(f"surface:    {stl} (µm; volume {doc['stl']['volume_um3']:.0f} µm³)")
        typer.echo("\n".join(lines))
    return doc


def register(app: typer.Typer) -> None:
    """Add the ``sem-measure`` command to a typer app."""

    @app.command("sem-measure")
    def sem_measure(
        top: Path = typer.Argument(..., help="Top-view SEM TIFF (lever, chip edge, ideally the tip side)."),
        side: Optional[Path] = typer.Option(None, "--side", help="Side-view SEM TIFF (tip height, cone angle)."),
        scale_um_per_px: Optional[float] = typer.Option(
            None, "--scale-um-per-px", help="Pixel size in µm/px (overrides the TIFF metadata)."),
        side_scale_um_per_px: Optional[float] = typer.Option(
            None, "--side-scale-um-per-px", help="Pixel size of the side view, if it differs."),
        base_probe: str = typer.Option(
            "multi75e-g", "--base-probe", help="Preset supplying k, f_free, tilt (SEM cannot measure them)."),
        probe_file: Optional[Path] = typer.Option(None, "--probe-file", help="Probe TOML supplying k, f_free, tilt instead."),
        tilt_deg: Optional[float] = typer.Option(None, "--tilt-deg", help="Mounting tilt φ in degrees."),
        as_json: kit.JsonOpt = False,
        png: Optional[Path] = typer.Option(None, "--png", help="Write an overlay PNG of detected edges and distances."),
        out: Optional[Path] = typer.Option(None, "--out", help="Probe TOML to write (default: TOP.probe.toml)."),
        stl: Optional[Path] = typer.Option(None, "--stl", help="Write the lever+tip surface as STL (µm; needs --side)."),
        apex_px: Optional[str] = typer.Option(None, "--apex-px", help="Tip apex X,Y in top-view pixels (override)."),
    ) -> None:
        """Measure L, w, Δx (top view) and H, cone angle (side view) and write a probe file."""
        run_sem_measure(top, side, scale_um_per_px=scale_um_per_px, side_scale_um_per_px=side_scale_um_per_px,
                        base_probe=base_probe, probe_file=probe_file, tilt_deg=tilt_deg, as_json=as_json,
                        png=png, out=out, stl=stl, apex_px=apex_px)
