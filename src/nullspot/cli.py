"""The ``nullspot`` command line (typer). Lab units at the edge; SI inside.

The model's own commands live here; the packages beside the model add theirs through
:data:`SUBCOMMAND_MODULES` (each module exposes ``register(app)`` and never imports this one).
Shared options, the one range/list parser, probe selection and JSON output are in
:mod:`nullspot.cli_kit`, whose docstring shows how to add a command.
"""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path
from typing import Optional

import typer

try:  # typer ≥ 0.28 vendors click
    from typer._click import exceptions as _click_exc
except ImportError:  # pragma: no cover - older typer depends on click
    from click import exceptions as _click_exc

from . import cli_kit as kit
from .cli_kit import (ConeModelOpt, JsonOpt, ModelName, ModelOpt, OutOpt, ProbeFileOpt, ProbeOpt,
                      QuietOpt, SchedulerOpt, WorkersOpt, default_k2_ratio, fmt, select_probe)
from .defaults import DEFAULT_CONE_STIFFNESS, DEFAULT_NORMAL_DAMPING, DISPLACEMENT_WINDOW, QUASISTATIC_HZ, SLOPE_WINDOW
from .errors import NullspotError, ParameterError

#: Modules beside the model that add commands: each exposes ``register(app)`` and imports only
#: typer and :mod:`nullspot.cli_kit` at module level (see the kit's docstring).
SUBCOMMAND_MODULES = (
    "nullspot.experiment.cli",
    "nullspot.fem3d.cli",
    "nullspot.instrument.cli",
    "nullspot.report.cli",
    "nullspot.sem.cli",
)

app = kit.new_app("nullspot: where the null spots and electrostatic blind spots of a PFM probe sit.")


def build_contact(
    model: str, k1: float, k2: Optional[float], k2_ratio: Optional[float], cone_model: Optional[str],
    kcone: float, c1: float, c2: float, psi_deg: float,
) -> Contact:
    """The contact the CLI options describe (m4 defaults to the full cone)."""
    from .contact import Contact

    if cone_model is None:
        tip = "cone-full" if model == "m4" else "rigid"
    else:
        tip = f"cone-{cone_model}"
    if k2 is None:
        k2_ratio = default_k2_ratio(model, k2_ratio)
    return Contact(
        normal_stiffness=k1, lateral_stiffness=k2, lateral_ratio=k2_ratio, normal_damping=c1,
        lateral_damping=c2, sample_slope=math.radians(psi_deg), tip_model=tip,
        cone_lateral_stiffness=kcone,
    )


@app.command("operating-points")
def operating_points_cmd(
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    model: ModelOpt = ModelName.m3,
    k1: float = typer.Option(1500.0, "--k1", help="Normal contact stiffness k1, N/m (Fig. 1: 1500)."),
    k2: Optional[float] = typer.Option(None, "--k2", help="Lateral contact stiffness k2, N/m "
                                       "(default 0; for m4 k2 = k1, the elastic-tip contact of Table S1)."),
    k2_ratio: Optional[float] = typer.Option(None, "--k2-ratio", help="k2 as a ratio of k1."),
    cone_model: ConeModelOpt = None,
    kcone: float = typer.Option(DEFAULT_CONE_STIFFNESS, "--kcone", help="Lateral cone stiffness, N/m."),
    c1: float = typer.Option(DEFAULT_NORMAL_DAMPING, "--c1", help="Normal contact damping c1, N·s/m."),
    c2: float = typer.Option(0.0, "--c2", help="Lateral contact damping c2, N·s/m."),
    psi_deg: float = typer.Option(0.0, "--psi-deg", help="Sample slope ψ, degrees."),
    quasistatic_hz: float = typer.Option(QUASISTATIC_HZ, "--quasistatic-hz",
                                         help="Frequency of the electrostatic blind spots, Hz."),
    overhang_width_ratio: float = typer.Option(1.0, "--overhang-width-ratio",
                                               help="Electrostatic width of the overhang, w_oh/w."),
    displacement_window: str = typer.Option("%g:%g" % DISPLACEMENT_WINDOW, "--displacement-window",
                                            help="x/L window of D-NS and D-ESBS."),
    slope_window: str = typer.Option("%g:%g" % SLOPE_WINDOW, "--slope-window",
                                     help="x/L window of S-NS and S-ESBS."),
    as_json: JsonOpt = False,
) -> None:
    """Contact resonance and the four operating points (D-NS, S-NS, D-ESBS, S-ESBS)."""
    from .nulls import operating_points

    pr = select_probe(probe, probe_file)
    contact = build_contact(model.value, k1, k2, k2_ratio, cone_model.value if cone_model else None,
                            kcone, c1, c2, psi_deg)
    ops = operating_points(
        pr, contact, model.value, quasistatic_hz=quasistatic_hz, overhang_width_ratio=overhang_width_ratio,
        displacement_window=_window(displacement_window, "--displacement-window"),
        slope_window=_window(slope_window, "--slope-window"),
    )
    d = ops.to_dict()
    if as_json:
        kit.echo_json(d)
        return
    typer.echo(f"probe {pr.name}   model {d['model']} ({d['tip_model']} tip)   k1 = {contact.normal_stiffness:g} N/m, "
               f"k2 = {contact.k2:g} N/m")
    f_cr = f"{d['f_cr_hz'] / 1e3:.3f} kHz" if d["f_cr_hz"] is not None else d["f_cr_note"]
    typer.echo(f"contact resonance f_CR = {f_cr}   undamped {d['f_undamped_hz'] / 1e3:.3f} kHz   "
               f"Q = {fmt(d['q_factor'], '.1f')}")
    typer.echo(f"contact at x/L = {d['contact_x_over_l']:.4f} ({pr.tip_setback * 1e6:.2f} µm from the end)   "
               f"rebound |z(L)|/max = {d['rebound']:.3f}")
    kit.echo_points(d)
    typer.echo(f"(NS at f_CR with piezo drive; ESBS at {quasistatic_hz / 1e3:g} kHz with body-electrostatic drive)")


def _window(text: str, option: str) -> tuple[float, float]:
    return kit.parse_span(text, option, unit="x/L", low=0.0, high=1.0, metavar="START:END", example="0.8:1")


def _k1_range(text: str, option: str = "--k1-range"):
    return kit.parse_range(text, option, "log", unit="N/m", max_points=kit.MAX_SWEEP_POINTS)


@app.command("sweep")
def sweep_cmd(
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    model: ModelOpt = ModelName.m4,
    cone_model: ConeModelOpt = None,
    kcone: float = typer.Option(DEFAULT_CONE_STIFFNESS, "--kcone", help="Lateral cone stiffness, N/m."),
    k2_ratio: Optional[float] = typer.Option(None, "--k2-ratio",
                                             help="k2/k1 (default 1 for m4, the elastic-tip contact; else 0)."),
    k1_range: str = typer.Option("1e2:1e6:60", "--k1-range", help="MIN:MAX:N log-spaced k1 grid, N/m."),
    c1: float = typer.Option(DEFAULT_NORMAL_DAMPING, "--c1", help="Normal contact damping c1, N·s/m."),
    quasistatic_hz: float = typer.Option(QUASISTATIC_HZ, "--quasistatic-hz", help="ESBS frequency, Hz."),
    second_mode: bool = typer.Option(False, "--second-mode", help="Also track the second mode (crossing/veering)."),
    refine: bool = typer.Option(True, "--refine/--no-refine", help="Locate transitions to 1 % in k1."),
    profiles: Optional[str] = typer.Option(None, "--profiles", help="Comma-separated k1 values (N/m) at which to "
                                           "add normalised on/off-resonance displacement profiles (Fig. 2B)."),
    out: OutOpt = None,
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted sweep written with --out."),
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    quiet: QuietOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Resonance and operating points over a k1 grid, with transitions located to 1 %."""
    from .store import ChunkStore
    from .studies.sweeps import SweepSpec, stiffness_sweep, sweep_json

    pr = select_probe(probe, probe_file)
    grid = _k1_range(k1_range)
    ratio = default_k2_ratio(model.value, k2_ratio)
    contact = build_contact(model.value, 1.0, None, ratio, cone_model.value if cone_model else None, kcone, c1, 0.0, 0.0)
    spec = SweepSpec(pr, contact, model.value, k2_ratio=ratio, quasistatic_hz=quasistatic_hz,
                     second_mode=second_mode, refine=refine)
    if resume and out is None:
        raise ParameterError("--resume needs --out (the file of the interrupted sweep)")
    store = ChunkStore(out, {"spec": spec.params(), "k1": grid.tolist()}, resume) if out is not None else None
    prof_k = kit.parse_list(profiles, "--profiles", unit="N/m", positive=True) if profiles else None
    ds = stiffness_sweep(spec, grid, scheduler=scheduler, workers=workers, progress=not quiet and not as_json,
                         store=store)
    if prof_k:
        from .studies.maps import normalized_profiles

        prof = normalized_profiles(pr, prof_k, model.value, contact, quasistatic_hz)
        prof = prof.rename({"x": "profile_x"})
        ds = ds.assign({f"profile_{k}": v for k, v in prof.data_vars.items()})
    if store is not None:
        store.finish(ds)
    d = sweep_json(ds)
    if as_json:
        kit.echo_json(d)
        return
    typer.echo(f"probe {pr.name}   model {model.value}   k2/k1 = {ratio:g}   {ds.sizes['k1']} points "
               f"({int(ds.refined.sum())} from refinement)")
    typer.echo(f"{'k1 (N/m)':>11s} {'f_CR (kHz)':>11s} {'D-NS':>8s} {'D-ESBS':>8s} {'S-NS x/L':>9s} {'S-ESBS x/L':>10s}"
               "   (D-* in µm from the free end)")
    step = max(1, ds.sizes["k1"] // 25)
    for i in range(0, ds.sizes["k1"], step):
        def pos(p):
            v = d[p]["from_end_um"][i]
            return "—" if v is None else f"{v:.2f}" + ("" if d[p]["kind"][i] == "interior" else "×")
        f_cr = d["f_cr_hz"][i]
        typer.echo(f"{d['k1'][i]:11.4g} {fmt(f_cr and f_cr / 1e3, '11.3f'):>11s} {pos('d_ns'):>8s} {pos('d_esbs'):>8s} "
                   f"{fmt(d['s_ns']['x_over_l'][i], '9.3f')} {fmt(d['s_esbs']['x_over_l'][i], '10.3f')}")
    typer.echo("× = boundary minimum (not an interior null)")
    for t in d["transitions"]:
        typer.echo(f"transition: {t['point']} {t['event']} at k1 = {t['k1']:.4g} N/m")
    if out is not None:
        typer.echo(f"wrote {out}")


def _finish(ds, out: Optional[Path]) -> None:
    if out is not None:
        from .store import write_netcdf

        write_netcdf(ds, out, option="--out")


@app.command("figures")
def figures_cmd(
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder for NAME.png and NAME.nc."),
    only: Optional[str] = typer.Option(None, "--only", help="Comma-separated figure names (default: all)."),
    from_nc: Optional[Path] = typer.Option(None, "--from-nc", help="Redraw every NAME.png from the NAME.nc files "
                                           "in this folder alone (PNGs into --out, default the same folder)."),
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    quiet: QuietOpt = False,
) -> None:
    """Regenerate the paper's model figures as PNG plus the netCDF behind each."""
    from .figures.render import redraw, render

    chosen = [n.strip() for n in only.split(",") if n.strip()] if only else None
    if from_nc is not None:
        done = redraw(from_nc, chosen, out, workers=workers, progress=not quiet)
    elif out is None:
        raise ParameterError("give --out FOLDER (or --from-nc FOLDER to redraw from existing .nc files)")
    else:
        done = render(out, chosen, workers=workers, scheduler=scheduler, progress=not quiet)
    for name, png, nc in done:
        typer.echo(f"{name}: {png} {nc}" if png else f"{name}: {nc}")


@app.command("map")
def map_cmd(
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    model: ModelOpt = ModelName.m4,
    k1: float = typer.Option(1e4, "--k1", help="Normal contact stiffness, N/m."),
    k2_ratio: Optional[float] = typer.Option(None, "--k2-ratio", help="k2/k1 (default 1 for m4, else 0)."),
    cone_model: ConeModelOpt = None,
    kcone: float = typer.Option(DEFAULT_CONE_STIFFNESS, "--kcone"),
    f_range_khz: Optional[str] = typer.Option(None, "--f-range-khz", help="FMIN:FMAX in kHz (default 0.5–1.5 f_CR)."),
    n_frequencies: int = typer.Option(400, "--n-frequencies"),
    drive: str = typer.Option("piezo", "--drive", help="piezo | electrostatic | combined (Table S2, Fig. 2)."),
    out: OutOpt = None,
    png: kit.PngOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Frequency–position map of slope and displacement (Fig. 2A)."""
    from .drive import Drive
    from .studies.maps import frequency_position_map

    pr = select_probe(probe, probe_file)
    ratio = default_k2_ratio(model.value, k2_ratio)
    contact = build_contact(model.value, k1, None, ratio, cone_model.value if cone_model else None, kcone,
                            DEFAULT_NORMAL_DAMPING, 0.0, 0.0)
    drives = {"piezo": Drive.piezo(), "electrostatic": Drive.body_electrostatic(),
              "combined": Drive.piezo() + Drive.body_electrostatic() + Drive(tip_force=1e-12)}
    fr = None
    if f_range_khz is not None:
        a, b = kit.parse_span(f_range_khz, "--f-range-khz", unit="kHz", positive=True)
        fr = (a * 1e3, b * 1e3)
    ds = frequency_position_map(pr, contact, model.value, drives[drive], fr, n_frequencies)
    _finish(ds, out)
    if png is not None:
        from .atomic import write_with
        from .figures.single import map_png

        write_with(png, lambda tmp: map_png(ds, tmp, pr.length), option="--png")
    summary = {k: ds.attrs[k] for k in ("f_cr_hz", "contact_x_over_l", "s_ns_x_over_l", "d_ns_x_over_l")}
    summary.update({"n_frequencies": ds.sizes["frequency"], "n_positions": ds.sizes["x"],
                    "f_min_hz": float(ds.frequency[0]), "f_max_hz": float(ds.frequency[-1])})
    if as_json:
        kit.echo_json(summary)
    else:
        for k, v in summary.items():
            typer.echo(f"{k:18s} {v:.6g}" if isinstance(v, float) else f"{k:18s} {v}")


@app.command("benchmark-models")
def benchmark_models_cmd(
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    k1_range: str = typer.Option("1e2:1e9:57", "--k1-range", help="MIN:MAX:N log grid, N/m."),
    kcone: float = typer.Option(DEFAULT_CONE_STIFFNESS, "--kcone"),
    out: OutOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Four-model benchmark m1–m4 (Suppl. Note 2, Fig. S16, Table S3)."""
    from .studies.benchmark import four_model_benchmark

    pr = select_probe(probe, probe_file)
    ds = four_model_benchmark(pr, _k1_range(k1_range), kcone)
    _finish(ds, out)
    summary = {}
    for m in ds.model.values:
        sel = ds.sel(model=m, ratio=0.85)
        inner = sel.d_ns_kind.values == "interior"
        summary[str(m)] = {
            "f_cr_plateau_hz": float(sel.f_cr_hz.values[-1]),
            "d_ns_interior_k1_min": float(ds.k1.values[inner][0]) if inner.any() else None,
            "d_ns_interior_k1_max": float(ds.k1.values[inner][-1]) if inner.any() else None,
            "d_ns_at_max_k1_um": float(sel.d_ns_from_end_um.values[-1]),
            "d_ns_kind_at_max_k1": str(sel.d_ns_kind.values[-1]),
        }
    if as_json:
        kit.echo_json({"k2_ratio": 0.85, "models": summary})
        return
    typer.echo("four-model benchmark, k2 = 0.85 k1 (zero contact damping)")
    for m, s in summary.items():
        typer.echo(f"{m}: plateau {s['f_cr_plateau_hz'] / 1e3:.1f} kHz; interior D-NS for k1 in "
                   f"[{fmt(s['d_ns_interior_k1_min'], '.3g')}, {fmt(s['d_ns_interior_k1_max'], '.3g')}] N/m; "
                   f"at the top of the grid {s['d_ns_at_max_k1_um']:.2f} µm ({s['d_ns_kind_at_max_k1']})")


@app.command("design")
def design_cmd(
    vary: list[str] = typer.Option(..., "--vary", help="Axis as FIELD=START:STOP:N in lab units, e.g. tilt_deg=0:20:21 "
                                   "(repeat for a full grid)."),
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    k_star: float = typer.Option(1e4, "--kstar", help="Contact stiffness k* (isotropic, through the cone), N/m."),
    kcone: float = typer.Option(DEFAULT_CONE_STIFFNESS, "--kcone"),
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    quiet: QuietOpt = False,
    out: OutOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """D-NS, D-ESBS and their separation over probe-geometry axes (Fig. S11)."""
    from .contact import Contact
    from .probe import LAB_FIELDS
    from .studies.design import design_study, parse_axis

    pr = select_probe(probe, probe_file)
    axes = dict(parse_axis(v, "--vary design axis") for v in vary)
    if len(axes) != len(vary):
        raise ParameterError("--vary names the same field twice; give each axis once")
    if math.prod(len(a) for a in axes.values()) > kit.MAX_SWEEP_POINTS:
        raise ParameterError(f"--vary asks for {math.prod(len(a) for a in axes.values())} design points; "
                             f"at most {kit.MAX_SWEEP_POINTS}")
    lab = {a: (k, sc) for k, (a, sc) in LAB_FIELDS.items() if a in axes and k in {v.split("=")[0].strip() for v in vary}}
    contact = Contact.isotropic(k_star, tip_model="cone-full", cone_lateral_stiffness=kcone)
    ds = design_study(pr, axes, contact, "m4", scheduler=scheduler, workers=workers, progress=not quiet and not as_json)
    _finish(ds, out)
    flat = ds.stack(point=list(axes))
    rows = []
    for i in range(flat.sizes["point"]):
        pt = flat.isel(point=i)
        coords = {lab[n][0]: float(pt[n]) / lab[n][1] for n in axes}
        rows.append({**coords, "d_ns_from_end_um": float(pt.d_ns_from_end_um), "d_ns_kind": str(pt.d_ns_kind.values),
                     "d_esbs_from_end_um": float(pt.d_esbs_from_end_um), "d_esbs_kind": str(pt.d_esbs_kind.values),
                     "separation_um": float(pt.separation_um), "error": str(pt.error.values)})
    if as_json:
        kit.echo_json({"axes": [lab[n][0] for n in axes], "points": rows})
        return
    typer.echo("  ".join(f"{lab[n][0]:>14s}" for n in axes) + f"  {'D-NS µm':>8s} {'D-ESBS µm':>10s} {'sep µm':>8s}")
    for r in rows:
        typer.echo("  ".join(f"{r[lab[n][0]]:14.4g}" for n in axes) + f"  {r['d_ns_from_end_um']:8.2f} "
                   f"{r['d_esbs_from_end_um']:10.2f}{'' if r['d_esbs_kind'] == 'interior' else '×'} "
                   f"{fmt(r['separation_um'] if math.isfinite(r['separation_um']) else None, '8.2f')}")
    typer.echo("× = no interior D-ESBS (it runs off the free end)")


@app.command("dc-ramp")
def dc_ramp_cmd(
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    model: ModelOpt = ModelName.m4,
    k1: float = typer.Option(5e3, "--k1"),
    k2_ratio: Optional[float] = typer.Option(None, "--k2-ratio"),
    bias_range: str = typer.Option("-6:6:13", "--bias-range", help="MIN:MAX:N of V_DC − V_CPD, V."),
    quasistatic_hz: float = typer.Option(QUASISTATIC_HZ, "--quasistatic-hz"),
    out: OutOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Quasistatic profiles over a DC-bias ramp; the pinch point is the D-ESBS (Fig. S3a)."""
    from .studies.dc_ramp import dc_ramp

    pr = select_probe(probe, probe_file)
    bias = kit.parse_range(bias_range, "--bias-range", "lin", unit="V", metavar="MIN:MAX:N")
    ratio = default_k2_ratio(model.value, k2_ratio)
    contact = build_contact(model.value, k1, None, ratio, None, DEFAULT_CONE_STIFFNESS, DEFAULT_NORMAL_DAMPING, 0.0, 0.0)
    ds = dc_ramp(pr, contact, model.value, bias, quasistatic_hz=quasistatic_hz)
    _finish(ds, out)
    keys = ("pinch_x_over_l", "pinch_from_end_um", "d_esbs_x_over_l", "d_esbs_from_end_um", "d_esbs_kind",
            "d_ns_from_end_um", "grid_step_um")
    summary = {k: ds.attrs[k] for k in keys}
    if as_json:
        kit.echo_json(summary)
    else:
        typer.echo(f"DC pinch at {summary['pinch_from_end_um']:.2f} µm from the end; direct D-ESBS "
                   f"{summary['d_esbs_from_end_um']:.2f} µm ({summary['d_esbs_kind']}); D-NS {summary['d_ns_from_end_um']:.2f} µm; "
                   f"grid step {summary['grid_step_um']:.3f} µm")


@app.command("calibrate-cone")
def calibrate_cone_cmd(
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    target_rebound: float = typer.Option(0.17, "--target-rebound", help="Rebound |z(L)|/max to match (FE: 0.17)."),
    k_star: float = typer.Option(1e5, "--kstar", help="Contact stiffness k*, N/m."),
    vary: str = typer.Option("kcone", "--vary", help="kcone (explicit cone, m4) or k2 (scalar spring, rigid tip)."),
    as_json: JsonOpt = False,
) -> None:
    """The k_cone (or scalar k2) that reproduces a target on-resonance rebound (Fig. S10a).

    Known disagreement: for the Multi75E-G at the paper's rebound 0.17 (k* = 1e5 N/m) this beam
    model needs k_cone ≈ 0.37 kN/m (explicit cone) or k2 ≈ 0.95 kN/m (scalar) at L = 225 µm
    (0.18 / 0.83 kN/m at the paper's 240 µm FE length), not the paper's ≈ 2 kN/m; nullspot's own
    3-D model (`nullspot fem3d`) has a rebound ≈ 0.05 (matched by k_cone ≈ 8 kN/m) with its default
    0.3 µm contact patch and 0.13 with a 25 nm one (docs/fem3d.md).
    """
    from .studies.calibration import calibrate_cone

    pr = select_probe(probe, probe_file)
    res = calibrate_cone(pr, target_rebound, k_star, vary)
    if as_json:
        kit.echo_json(res)
    else:
        typer.echo(f"{vary} = {res['value_n_per_m']:.4g} N/m gives rebound {res['rebound']:.4f} at k* = {k_star:g} N/m "
                   f"(D-NS {res['d_ns_from_end_um']:.2f} µm, D-ESBS {res['d_esbs_from_end_um']:.2f} µm from the end)")


@app.command("budget")
def budget_cmd(
    tolerance: list[str] = typer.Option([], "--tolerance", help="σ of a probe field in lab units, e.g. tilt_deg=1 "
                                        "(repeat; fields: length_um, width_um, tip_height_um, tilt_deg, tip_setback_um, "
                                        "spring_constant_n_per_m)."),
    probe: ProbeOpt = None,
    probe_file: ProbeFileOpt = None,
    kstar_range: str = typer.Option("2e3:1e5", "--kstar-range", help="MIN:MAX of k* (log-uniform), N/m."),
    samples: int = typer.Option(200, "--samples", help="Monte Carlo samples."),
    threshold_pm: Optional[float] = typer.Option(None, "--threshold-pm", help="Electrostatic error threshold, pm/V."),
    threshold_pct: Optional[float] = typer.Option(None, "--threshold-pct", help="Error threshold, % of the piezo signal."),
    seed: int = typer.Option(0, "--seed"),
    scheduler: SchedulerOpt = None,
    workers: WorkersOpt = None,
    quiet: QuietOpt = False,
    out: OutOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Probe-variability error budget: D-NS, D-ESBS, separation and laser-misplacement errors (Monte Carlo)."""
    from .probe import LAB_FIELDS
    from .studies.budget import TOLERANCE_FIELDS, error_budget, summarize

    pr = select_probe(probe, probe_file)
    tol = {}
    for t in tolerance:
        key, val = kit.split_assignment(t, "--tolerance", metavar="FIELD=SIGMA", example="tilt_deg=1")
        if key not in LAB_FIELDS or LAB_FIELDS[key][0] not in TOLERANCE_FIELDS:
            valid = [k for k, (a, _) in LAB_FIELDS.items() if a in TOLERANCE_FIELDS]
            raise ParameterError(f"{key!r} is not a toleranced probe field; use one of {', '.join(valid)}")
        v = kit.check_number(val, f"--tolerance {key}", low=0.0)
        tol[LAB_FIELDS[key][0]] = v * LAB_FIELDS[key][1]
    lo, hi = kit.parse_span(kstar_range, "--kstar-range", unit="N/m", positive=True)
    ds = error_budget(pr, tol, (lo, hi), samples, threshold_pm_per_v=threshold_pm, threshold_pct=threshold_pct,
                      seed=seed, scheduler=scheduler, workers=workers, progress=not quiet and not as_json)
    _finish(ds, out)
    summ = summarize(ds)
    if as_json:
        kit.echo_json(summ)
        return
    typer.echo(f"{summ['samples']} samples, k* {lo:g}–{hi:g} N/m; interior D-ESBS in "
               f"{100 * summ['fraction_with_interior_desbs']:.0f} %")
    for k, lab in (("d_ns_from_end_um", "D-NS from end (µm)"), ("d_esbs_from_end_um", "D-ESBS from end (µm)"),
                   ("separation_um", "D-NS − D-ESBS (µm)"), ("gradient_pm_per_v_per_um", "error gradient (pm/V/µm)"),
                   ("gradient_pct_per_um", "error gradient (%/µm)"), ("parked_error_pm_per_v", "parked error (pm/V)"),
                   ("parked_error_pct", "parked error (%)")):
        v = summ[k]
        if v.get("n"):
            typer.echo(f"{lab:28s} median {v['p50']:9.4g}   5–95 % [{v['p05']:.4g}, {v['p95']:.4g}]")
    for k in ("p_error_above_threshold_pm", "p_error_above_threshold_pct"):
        if k in summ:
            typer.echo(f"P(parked error > threshold): {summ[k]:.3f} ({k.rsplit('_', 1)[-1]})")


def register_subcommands(target: typer.Typer = app, modules: tuple[str, ...] = SUBCOMMAND_MODULES) -> None:
    """Let each module of ``modules`` add its commands to ``target`` (its ``register(app)``)."""
    for name in modules:
        importlib.import_module(name).register(target)


register_subcommands()


@app.callback()
def _root() -> None:
    """nullspot command line."""


def _app_for(args: list[str]) -> typer.Typer:
    """The app to run ``args``: when they name one command, an app holding only that command, so
    typer builds the options of that command alone (it builds every command's otherwise)."""
    chosen = [c for c in app.registered_commands if args and c.name == args[0]]
    if len(chosen) != 1:
        return app
    one = kit.new_app(app.info.help)
    one.registered_commands = chosen
    one.registered_callback = app.registered_callback
    return one


def main(argv: Optional[list[str]] = None) -> int:
    """Console entry point: one-line errors and a non-zero exit code on bad input."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args:
        args = ["--help"]
    from .parallel import limit_blas_threads

    limit_blas_threads(1)  # the solver's products are small: BLAS threads only compete (and spin), see its docstring
    try:
        _app_for(args)(args=args, standalone_mode=False, prog_name="nullspot")
    except NullspotError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except _click_exc.ClickException as exc:
        typer.echo(f"error: {' '.join(exc.format_message().split())}", err=True)
        return 2
    except OSError as exc:  # a file the command could not read or write: one line, not a traceback
        where = f"{exc.filename}: " if exc.filename else ""
        typer.echo(f"error: {where}{exc.strerror or exc}", err=True)
        return 1
    except (KeyboardInterrupt, getattr(_click_exc, "Abort", KeyboardInterrupt)):
        typer.echo("aborted", err=True)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
