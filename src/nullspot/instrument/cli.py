"""``nullspot acquire`` (the load × position workflow on an instrument), ``instruments`` (the registered
drivers), ``calibrate`` and ``fit-sweep``.

``register(app)`` adds them to a typer app; module level imports only typer and the CLI kit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .. import cli_kit as kit
from ..cli_kit import JsonOpt, ProbeFileOpt, ProbeOpt, QuietOpt
from ..errors import ParameterError


def _loads(text: str) -> list[float]:
    return kit.parse_list(text, "--loads", unit="nN", positive=True)


def _positions(text: str):
    return kit.parse_range(text, "--positions", "step", unit="µm", max_points=kit.MAX_POSITIONS)


def _write_report(out: Path, cfg, quiet: bool) -> Path:
    """``acquire --report``: the run report OUT/report.html (probe, detection, spot of a virtual
    instrument's config; the report's defaults for other instruments)."""
    from ..report.cli import write_run_report

    kw = {} if cfg is None else {"probe": cfg.probe, "detection": cfg.detection, "spot_um": cfg.spot_diameter_um}
    return write_run_report(out, out / "report.html", progress=not quiet, **kw)[0]


def register(app: typer.Typer) -> None:
    """Add ``acquire``, ``instruments``, ``calibrate`` and ``fit-sweep`` to ``app``."""

    @app.command("acquire")
    def acquire_cmd(
        instrument: str = typer.Option("virtual", "--instrument",
                                       help="virtual | replay:DIR | asylum[:SETTINGS.toml] | any registered driver "
                                            "(see `nullspot instruments`)."),
        igor_progid: Optional[str] = typer.Option(None, "--igor-progid",
                                                  help="COM ProgID of Igor Pro for --instrument asylum "
                                                       "(default IgorPro.Application)."),
        loads: Optional[str] = typer.Option(None, "--loads", help="Comma-separated loads, nN (default 250,750,1250,1750; "
                                                               "a replay: the recorded loads)."),
        positions: Optional[str] = typer.Option(None, "--positions", help="Laser stage positions START:STOP:STEP, µm "
                                                                       "(default: the virtual instrument's 30 positions, "
                                                                       "1 µm apart, covering its model's NS and ESBS at "
                                                                       "the loads; a replay: the recorded ones; others "
                                                                       "0:30:1)."),
        out: Path = typer.Option(..., "--out", help="Run folder."),
        seed: int = typer.Option(0, "--seed", help="Noise seed of the virtual instrument."),
        detection: str = typer.Option("displacement", "--detection", help="displacement (interferometer) | slope (OBD)."),
        resume: bool = typer.Option(False, "--resume", help="Continue an interrupted run in --out."),
        tip_radius_nm: float = typer.Option(150.0, "--tip-radius-nm", help="Hertz tip radius, nm."),
        reduced_modulus_gpa: float = typer.Option(150.0, "--reduced-modulus-gpa", help="Hertz reduced modulus, GPa."),
        friction_nn: float = typer.Option(0.05, "--friction-nn", help="AC lateral friction force amplitude, nN."),
        noise_fm: float = typer.Option(5.0, "--noise-fm-per-rthz", help="Detector noise, fm/√Hz."),
        spot_um: float = typer.Option(4.0, "--spot-um", help="Laser spot 1/e² diameter, µm."),
        drift: float = typer.Option(0.0, "--drift-per-hour", help="Relative contact-stiffness drift per hour."),
        fail_at_step: Optional[int] = typer.Option(None, "--fail-at-step", hidden=True),
        adaptive_tol_um: Optional[float] = typer.Option(None, "--adaptive-tol-um",
                                                        help="Adaptive D-NS search (tunes only) until its 95 % interval "
                                                             "is narrower than this, within the --positions span."),
        quiet: QuietOpt = False,
        as_json: JsonOpt = False,
        report: bool = typer.Option(False, "--report", help="At the end, write the run report OUT/report.html "
                                                            "(as `nullspot report`)."),
    ) -> None:
        """Tunes and PFM images at every load × laser position, as an Asylum run folder."""
        from contextlib import ExitStack

        from .registry import open_instrument, parse_spec
        from .workflow import acquire

        name, _ = parse_spec(instrument)
        if igor_progid is not None and name != "asylum":
            raise ParameterError(f"--igor-progid applies to --instrument asylum, not {instrument!r}")
        options: dict = {}
        if name == "virtual":
            from .virtual import VirtualConfig

            options["config"] = VirtualConfig(detection=detection, seed=seed, tip_radius_m=tip_radius_nm * 1e-9,
                                              reduced_modulus_pa=reduced_modulus_gpa * 1e9,
                                              friction_force_n=friction_nn * 1e-9, noise_pm_per_rthz=noise_fm * 1e-3,
                                              spot_diameter_um=spot_um, stiffness_drift_per_hour=drift,
                                              fail_at_step=fail_at_step)
        elif name == "asylum" and igor_progid is not None:
            options["progid"] = igor_progid
        with ExitStack() as stack:
            inst = open_instrument(instrument, **options)
            if callable(getattr(inst, "close", None)):  # drivers holding hardware make it safe on exit
                stack.callback(inst.close)
            load_list = _loads(loads) if loads is not None else list(getattr(inst, "loads_nn", None)
                                                                     or [250.0, 750.0, 1250.0, 1750.0])
            recorded = getattr(inst, "positions_um", None)
            if positions is not None:
                span = _positions(positions)
            elif recorded is not None:
                span = recorded
            else:  # an instrument with a model: 30 positions covering its predicted NS and ESBS
                from .workflow import model_positions_um

                span = model_positions_um(inst, load_list) or _positions("0:30:1")
            if adaptive_tol_um is not None:
                _adaptive(inst, load_list, span, adaptive_tol_um, out, as_json,
                          report=(lambda: _write_report(out, options.get("config"), quiet or as_json)) if report else None)
                return
            summary = acquire(inst, load_list, span, out, resume=resume, progress=not quiet and not as_json)
        if report:
            summary["report"] = str(_write_report(out, options.get("config"), quiet or as_json))
        if as_json:
            kit.echo_json(summary)
        else:
            typer.echo(f"acquired {summary['acquired']} positions × loads into {summary['run']}"
                       + (f"; model truth in {summary['truth']}" if summary["truth"] else "")
                       + (f"; report {summary['report']}" if report else ""))

    @app.command("instruments")
    def instruments_cmd(as_json: JsonOpt = False) -> None:
        """Registered instrument drivers (entry points nullspot.instruments) and whether each is usable here."""
        from .registry import list_instruments

        infos = list_instruments()
        if as_json:
            kit.echo_json({"instruments": [i.to_dict() for i in infos]})
            return
        for i in infos:
            typer.echo(f"{i.name:10s} {'usable' if i.usable else 'not usable here'}: {i.description} "
                       f"[{i.usage}; {i.entry_point} from {i.distribution}]")
            if not i.usable:
                typer.echo(f"{'':10s} {i.reason}")

    @app.command("calibrate")
    def calibrate_cmd(
        f1_khz: float = typer.Option(..., "--f1-khz", help="Measured first free resonance, kHz."),
        f2_khz: Optional[float] = typer.Option(None, "--f2-khz", help="Second free resonance, kHz (→ tip mass)."),
        q1: Optional[float] = typer.Option(None, "--q1", help="Q of the first free mode (→ air damping)."),
        q2: Optional[float] = typer.Option(None, "--q2", help="Q of the second free mode (consistency check)."),
        fcr_khz: Optional[float] = typer.Option(None, "--fcr-khz", help="Measured contact resonance, kHz (→ k1)."),
        qcr: Optional[float] = typer.Option(None, "--qcr", help="Q of the contact resonance (→ c1)."),
        k2_ratio: float = typer.Option(1.0, "--k2-ratio", help="k2/k1 assumed for the contact."),
        probe: ProbeOpt = None,
        probe_file: ProbeFileOpt = None,
        out: Optional[Path] = typer.Option(None, "--out", help="Write the calibrated probe as TOML."),
        as_json: JsonOpt = False,
    ) -> None:
        """Lever mass, tip mass, air damping, k1 and c1 from measured resonances."""
        import numpy as np

        from ..probe import dump_probe
        from .calibrate import calibrate_contact, calibrate_free

        pr = kit.select_probe(probe, probe_file)
        free = calibrate_free(pr, f1_khz * 1e3, None if f2_khz is None else f2_khz * 1e3, q1, q2)
        cal = free.pop("probe")
        result: dict = {"mass_ng": free["mass_kg"] * 1e12, "tip_mass_ng": free["tip_mass_kg"] * 1e12,
                        "air_damping_per_s": free["air_damping_per_s"]}
        if "q2_predicted" in free:
            result["q2_predicted"] = free["q2_predicted"]
        if fcr_khz is not None:
            c = calibrate_contact(cal, fcr_khz * 1e3, qcr, k2_ratio)
            result.update({k: v for k, v in c.items() if k != "residual"})
        if out is not None:
            from ..atomic import write_atomic

            write_atomic(out, dump_probe(cal.replace(name=f"{cal.name}-calibrated")), option="--out")
            result["probe_file"] = str(out)
        if as_json:
            kit.echo_json(result)
        else:
            for k, v in result.items():
                typer.echo(f"{k:22s} {v:.6g}" if isinstance(v, (float, np.floating)) else f"{k:22s} {v}")

    @app.command("fit-sweep")
    def fit_sweep_cmd(
        paths: list[Path] = typer.Argument(..., help="Tune files or a folder."),
        log: Optional[Path] = typer.Option(None, "--log", help="Laser-sweep log CSV (default: found in the folder)."),
        probe: ProbeOpt = None,
        probe_file: ProbeFileOpt = None,
        detection: str = typer.Option("displacement", "--detection", help="displacement | slope."),
        origin_from_end_um: float = typer.Option(35.0, "--origin-from-end-um",
                                                 help="First guess: distance of stage position 0 from the free end, µm."),
        free: str = typer.Option("", "--free", help="Extra fit parameters, comma-separated: kcone,tilt,setback."),
        spot_um: float = typer.Option(4.0, "--spot-um", help="Laser spot 1/e² diameter, µm."),
        as_json: JsonOpt = False,
    ) -> None:
        """Fit k*, c1, stage origin (and optionally k_cone, tilt, setback) to a spectrogram; predict NS/ESBS."""
        from ..experiment import spectrogram_from_files
        from ..experiment.io import find_log
        from .fit import fit_sweep

        pr = kit.select_probe(probe, probe_file)
        if log is None and len(paths) == 1 and paths[0].is_dir():
            log = find_log(paths[0])
        spec, _ = spectrogram_from_files([str(p) for p in paths], log=log)
        from .fit import OPTIONAL

        names = tuple(n.strip() for n in free.split(",") if n.strip())
        if any(n not in OPTIONAL for n in names):
            raise ParameterError(f"--free must list some of {', '.join(OPTIONAL)}, got {free!r}")
        res = fit_sweep(spec, pr, detection=detection, origin_from_end_um=origin_from_end_um, free=names,
                        spot_diameter_um=spot_um).to_dict()
        if as_json:
            kit.echo_json(res)
            return
        for n, v in res["parameters"].items():
            typer.echo(f"{n:8s} {kit.fmt(v['value'], '.6g')} ± {kit.fmt(v['stderr'], '.2g')}")
        f_cr = res["f_cr_hz"]
        typer.echo(f"k* = {kit.fmt(res['k_star_n_per_m'], '.4g')} N/m, f_CR = {kit.fmt(f_cr and f_cr / 1e3, '.3f')} kHz")
        for key, lab in (("ns", "null spot"), ("esbs", "blind spot")):
            ci = res[f"{key}_ci_um"]
            typer.echo(f"{lab:10s} {kit.fmt(res[f'{key}_um'], '.3f')} µm"
                       + (f"  95% CI [{kit.fmt(ci[0], '.3f')}, {kit.fmt(ci[1], '.3f')}]" if ci else ""))


def _adaptive(inst, loads: list[float], span, tol_um: float, out: Path, as_json: bool, report=None) -> None:
    """``acquire --adaptive-tol-um``: the adaptive D-NS search per load (tunes only)."""
    import numpy as np

    from ..atomic import folder_lock
    from .adaptive import adaptive_d_ns

    lo, hi = float(np.min(span)), float(np.max(span))
    runs = []
    with folder_lock(out):  # a second writer of the same folder gets an error naming this pid
        for load in loads:
            folder = out / f"L{int(round(load))}nN"
            folder.mkdir(exist_ok=True)
            r = adaptive_d_ns(inst, load, (lo, hi), tol_um=tol_um, max_points=max(len(span), 5), folder=folder)
            if hasattr(inst, "truth"):
                r["truth_ns_um"] = inst.truth(load, (lo, hi))["ns_um"]
            r["dense_positions"] = len(span)
            runs.append(r)
    written = report() if report is not None else None
    if as_json:
        kit.echo_json({"adaptive": runs, **({"report": str(written)} if written else {})})
        return
    for r in runs:
        ci = r["d_ns_ci_um"]
        typer.echo(f"{r['load_nN']:g} nN: D-NS {r['d_ns_um']:.3f} µm, CI [{ci[0]:.3f}, {ci[1]:.3f}] after "
                   f"{r['n_positions']} positions (dense sweep: {r['dense_positions']})"
                   + (f"; model truth {r['truth_ns_um']:.3f} µm" if "truth_ns_um" in r else ""))
    if written:
        typer.echo(f"report: {written}")
