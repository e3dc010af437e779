"""``nullspot fem3d``: the 3-D electromechanical model at one contact stiffness.

Wire it into the main app with ``nullspot.fem3d.cli.register(app)``. Importing this module does
not import NGSolve; running the command without it raises a one-line
:class:`~nullspot.fem3d.errors.FEMNotInstalledError`.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from .. import cli_kit as kit
from ..cli_kit import fmt


class MeshLevel(str, Enum):
    coarse = "coarse"
    default = "default"
    fine = "fine"


def run_fem3d(probe: Optional[str] = None, probe_file: Optional[Path] = None, k_star: float = 1e5,
              cone_field: bool = True, mesh: str = "default", stl: Optional[Path] = None) -> dict:
    """The command's work (also callable from Python): the JSON document."""
    from .errors import require_ngsolve

    pr = kit.select_probe(probe, probe_file)
    kit.positive(k_star, "--kstar", unit="N/m")
    require_ngsolve()
    from .geometry import ProbeGeometry
    from .model import run

    geo = ProbeGeometry.from_stl(stl, pr) if stl is not None else None
    return run(pr, k_star, mesh=mesh, cone_field=cone_field, geometry=geo)


def register(app: typer.Typer) -> None:
    """Add the ``fem3d`` command to ``app``."""

    @app.command("fem3d")
    def fem3d_cmd(
        probe: kit.ProbeOpt = None,
        probe_file: kit.ProbeFileOpt = None,
        k_star: float = typer.Option(..., "--kstar", help="Isotropic contact stiffness kx = ky = kz = k*, N/m."),
        no_cone_field: bool = typer.Option(False, "--no-cone-field",
                                           help="Drop the tip cone's share of the electrostatic traction."),
        mesh: MeshLevel = typer.Option(MeshLevel.default, "--mesh", help="Mesh density coarse|default|fine."),
        stl: Optional[Path] = typer.Option(None, "--stl", help="SEM-derived probe surface (STL, µm) instead "
                                           "of the parametric lever + pyramid."),
        as_json: kit.JsonOpt = False,
    ) -> None:
        """3-D FE model (NGSolve): f_CR, D-NS, S-NS, D-ESBS, S-ESBS, rebound at one k*."""
        d = run_fem3d(probe, probe_file, k_star, not no_cone_field, mesh.value, stl)
        if as_json:
            kit.echo_json(d)
            return
        typer.echo(f"probe {d['probe']}   fem3d   k* = {d['k_star']:g} N/m   cone field {'on' if d['cone_field'] else 'off'}")
        typer.echo(f"mesh {d['mesh']}: {d['n_elements']} tetrahedra ({d['n_probe_elements']} in the probe), "
                   f"{d['n_dofs']} displacement + {d['electrostatic_dofs']} potential DOFs, "
                   f"{d['seconds']:.1f} s, peak memory {d['peak_memory_mb']:.0f} MB")
        typer.echo(f"contact resonance f_CR = {d['f_cr_hz'] / 1e3:.3f} kHz   undamped {d['f_undamped_hz'] / 1e3:.3f} kHz   "
                   f"Q = {fmt(d['q_factor'], '.1f')}   rebound |z(L)|/max = {d['rebound']:.3f}")
        kit.echo_points(d)
        typer.echo(f"D-NS − D-ESBS = {fmt(d['separation_cone_field_on_um'], '.2f')} µm with the cone's field, "
                   f"{fmt(d['separation_cone_field_off_um'], '.2f')} µm without")
        typer.echo(f"beam model, rebound-matched for this geometry: k_cone = {fmt(d['k_cone_n_per_m'], '.4g')} N/m "
                   f"(explicit cone, m4), scalar k2 = {fmt(d['k2_scalar_n_per_m'], '.4g')} N/m "
                   "(the paper's k_cone ≈ 2 kN/m was matched to its COMSOL rebound ≈ 0.17)")
