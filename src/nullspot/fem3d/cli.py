"""``nullspot fem3d``: the 3-D electromechanical model at one contact stiffness.

Wire it into the main app with ``nullspot.fem3d.cli.register(app)``. Importing this module does
not import NGSolve; running the command without it raises a one-line
:class:`~nullspot.fem3d.errors.FEMNotInstalledError`.
"""

from __future__ import annotations

import json
import math
from enum import Enum
from pathlib import Path
from typing import Optional

import typer


class MeshLevel(str, Enum):
    coarse = "coarse"
    default = "default"
    fine = "fine"


def run_fem3d(probe: Optional[str] = None, probe_file: Optional[Path] = None, k_star: float = 1e5,
              cone_field: bool = True, mesh: str = "default", stl: Optional[Path] = None) -> dict:
    """The command's work (also callable from Python): the JSON document."""
    from ..errors import ParameterError
    from ..probe import load_probe, preset
    from .errors import require_ngsolve

    if probe is not None and probe_file is not None:
        raise ParameterError("give --probe or --probe-file, not both")
    pr = load_probe(probe_file) if probe_file is not None else preset(probe or "multi75e-g")
    if not (math.isfinite(k_star) and k_star > 0):
        raise ParameterError(f"--kstar must be a positive stiffness in N/m, got {k_star!r}")
    require_ngsolve()
    from .geometry import ProbeGeometry
    from .model import run

    geo = ProbeGeometry.from_stl(stl, pr) if stl is not None else None
    return run(pr, k_star, mesh=mesh, cone_field=cone_field, geometry=geo)


def _fmt(v, spec):
    return "—" if v is None else format(v, spec)


def register(app: typer.Typer) -> None:
    """Add the ``fem3d`` command to ``app``."""

    @app.command("fem3d")
    def fem3d_cmd(
        probe: Optional[str] = typer.Option(None, "--probe", help="Built-in probe preset (default multi75e-g)."),
        probe_file: Optional[Path] = typer.Option(None, "--probe-file", help="Probe TOML file."),
        k_star: float = typer.Option(..., "--kstar", help="Isotropic contact stiffness kx = ky = kz = k*, N/m."),
        no_cone_field: bool = typer.Option(False, "--no-cone-field",
                                           help="Drop the tip cone's share of the electrostatic traction."),
        mesh: MeshLevel = typer.Option(MeshLevel.default, "--mesh", help="Mesh density coarse|default|fine."),
        stl: Optional[Path] = typer.Option(None, "--stl", help="SEM-derived probe surface (STL, µm) instead "
                                           "of the parametric lever + pyramid."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """3-D FE model (NGSolve): f_CR, D-NS, S-NS, D-ESBS, S-ESBS, rebound at one k*."""
        d = run_fem3d(probe, probe_file, k_star, not no_cone_field, mesh.value, stl)
        if as_json:
            typer.echo(json.dumps(d, default=float))
            return
        typer.echo(f"probe {d['probe']}   fem3d   k* = {d['k_star']:g} N/m   cone field {'on' if d['cone_field'] else 'off'}")
        typer.echo(f"mesh {d['mesh']}: {d['n_elements']} tetrahedra ({d['n_probe_elements']} in the probe), "
                   f"{d['n_dofs']} displacement + {d['electrostatic_dofs']} potential DOFs, "
                   f"{d['seconds']:.1f} s, peak memory {d['peak_memory_mb']:.0f} MB")
        typer.echo(f"contact resonance f_CR = {d['f_cr_hz'] / 1e3:.3f} kHz   undamped {d['f_undamped_hz'] / 1e3:.3f} kHz   "
                   f"Q = {_fmt(d['q_factor'], '.1f')}   rebound |z(L)|/max = {d['rebound']:.3f}")
        typer.echo(f"{'point':8s} {'x/L':>8s} {'from end (µm)':>14s} {'depth':>10s}  kind")
        for key, label in (("d_ns", "D-NS"), ("s_ns", "S-NS"), ("d_esbs", "D-ESBS"), ("s_esbs", "S-ESBS")):
            p = d[key]
            typer.echo(f"{label:8s} {_fmt(p['x_over_l'], '8.4f')} {_fmt(p['from_end_um'], '14.2f')} "
                       f"{_fmt(p['depth'], '10.2e')}  {p['kind']}")
        typer.echo(f"D-NS − D-ESBS = {_fmt(d['separation_um'], '.2f')} µm")
