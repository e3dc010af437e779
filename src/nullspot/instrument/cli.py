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
    kw = {} if cfg is None else {"probe": cfg.probe, "detection": cfg.detection, "spot_um": cfg.spot_diameter_um}
    return kit.run_finisher("report", out, progress=not quiet, **kw)


def register(app: typer.Typer) -> None:
    """Add ``acquire``, ``instruments``, ``calibrate`` and ``fit-sweep`` to ``app``."""

    @app.command("acquire")
    def acquire_cmd(
        instrument: str = typer.Option("virtual", "--instrument",
                                       help="virtual | virtual:real | replay:DIR | asylum[:SETTINGS.toml] | any registered driver "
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

        name, target = parse_spec(instrument)
        if igor_progid is not None and name != "asylum":
            raise ParameterError(f"--igor-progid applies to --instrument asylum, not {instrument!r}")
        options: dict = {}
        if name == "virtual":
            from .virtual import VirtualConfig, realistic_config

            preset_kw = {"detection": detection, "seed": seed, "friction_force_n": friction_nn * 1e-9,
                         "spot_diameter_um": spot_um, "fail_at_step": fail_at_step}
            if target == "real":
                options["config"] = realistic_config(**preset_kw)
            else:
                options["config"] = VirtualConfig(tip_radius_m=tip_radius_nm * 1e-9,
                                                  reduced_modulus_pa=reduced_modulus_gpa * 1e9,
                                                  noise_pm_per_rthz=noise_fm * 1e-3, stiffness_drift_per_hour=drift,
                                                  **preset_kw)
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
                _adaptive(inst, load_list, span, adaptive_tol_um, out, as_json, resume,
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
        f2_khz: Optional[float] = typer.Option(None, "--f2-khz", help="Second free resonance, kHz (→ tip mass; "
                                               "up to 5 % below the uniform-beam ratio is taken as taper, tip mass 0)."),
        q1: Optional[float] = typer.Option(None, "--q1", help="Q of the first free mode (→ air damping)."),
        q2: Optional[float] = typer.Option(None, "--q2", help="Q of the second free mode (consistency check)."),
        fcr_khz: Optional[float] = typer.Option(None, "--fcr-khz", help="Measured contact resonance, kHz (→ k1)."),
        qcr: Optional[float] = typer.Option(None, "--qcr", help="Q of the contact resonance (→ c1)."),
        f1_se_khz: float = typer.Option(0.0, "--f1-se-khz", help="Standard error of --f1-khz, kHz."),
        f2_se_khz: float = typer.Option(0.0, "--f2-se-khz", help="Standard error of --f2-khz, kHz."),
        q1_se: float = typer.Option(0.0, "--q1-se", help="Standard error of --q1."),
        fcr_se_khz: float = typer.Option(0.0, "--fcr-se-khz", help="Standard error of --fcr-khz, kHz."),
        qcr_se: float = typer.Option(0.0, "--qcr-se", help="Standard error of --qcr."),
        k2_ratio: float = typer.Option(1.0, "--k2-ratio", help="k2/k1 assumed for the contact."),
        probe: ProbeOpt = None,
        probe_file: ProbeFileOpt = None,
        out: Optional[Path] = typer.Option(None, "--out", help="Write the calibrated probe as TOML."),
        as_json: JsonOpt = False,
    ) -> None:
        """Lever mass, tip mass, air damping, k1 and c1 from measured resonances (with standard errors
        propagated from the given frequency/Q uncertainties)."""
        import numpy as np

        from ..probe import dump_probe
        from .calibrate import calibrate_contact, calibrate_free, calibration_uncertainty

        # the frequencies, Qs and their standard errors are checked as they are parsed (cli_kit.OPTION_RULES)
        pr = kit.select_probe(probe, probe_file)

        def run(f1, f2, q_1, fcr, q_cr):
            free = calibrate_free(pr, f1 * 1e3, None if f2 is None else f2 * 1e3, q_1, q2)
            cal = free.pop("probe")
            r = {"mass_ng": free["mass_kg"] * 1e12, "tip_mass_ng": free["tip_mass_kg"] * 1e12,
                 "air_damping_per_s": free["air_damping_per_s"], "_probe": cal}
            for k in ("q2_predicted", "mode_ratio_mismatch"):
                if k in free:
                    r[k] = free[k]
            if fcr is not None:
                c = calibrate_contact(cal, fcr * 1e3, q_cr, k2_ratio)
                r.update({k: v for k, v in c.items() if k != "residual"})
            return r

        inputs = {"f1": f1_khz, "f2": f2_khz, "q_1": q1, "fcr": fcr_khz, "q_cr": qcr}
        result = run(**inputs)
        cal = result.pop("_probe")
        errors = {"f1": f1_se_khz, "f2": f2_se_khz, "q_1": q1_se, "fcr": fcr_se_khz, "q_cr": qcr_se}
        if any(errors.values()):
            outputs = ("mass_ng", "tip_mass_ng", "air_damping_per_s", "k1_n_per_m", "c1_n_s_per_m")
            se = calibration_uncertainty(run, inputs, errors, outputs, base=result)
            result.update({f"{k}_se": v for k, v in se.items() if k in result})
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
        paths: list[Path] = typer.Argument(..., help="A sweep folder (or its tune files)."),
        log: Optional[Path] = typer.Option(None, "--log", help="Laser-sweep log CSV (default: found in the folder)."),
        probe: ProbeOpt = None,
        probe_file: ProbeFileOpt = None,
        detection: str = typer.Option("displacement", "--detection", help="displacement | slope."),
        spot_um: float = typer.Option(4.0, "--spot-um", help="Laser spot 1/e² diameter, µm."),
        png: kit.PngOpt = None,
        as_json: JsonOpt = False,
    ) -> None:
        """Fit the beam model (k*, c1, stage origin, f_free unless --probe-file) to a sweep's tunes and
        predict D-NS, S-NS, D-ESBS, S-ESBS with 95 % intervals; a fit that fails exits non-zero."""
        import numpy as np

        from .fit import FitFailed, fit_sweep, load_sweep, plot_fit

        # --detection, --spot-um and --png are checked as they are parsed (cli_kit.OPTION_RULES)
        pr = kit.select_probe(probe, probe_file)
        spec = load_sweep(paths, log)
        fit = fit_sweep(spec, pr, calibrated=probe_file is not None, detection=detection, spot_diameter_um=spot_um)
        res = fit.to_dict()
        if png is not None:
            plot_fit(fit, spec, png)
            res["png"] = str(png)
        if as_json:
            kit.echo_json(res)
        else:
            typer.echo(f"k* = {res['k_star_n_per_m']:.4g} N/m, c1 = {res['c1_n_s_per_m']:.3g} N·s/m, "
                       f"f_free = {res['f_free_hz'] / 1e3:.3f} kHz, stage origin {res['origin_from_end_um']:.2f} µm "
                       "from the free end")
            f_cr = res["f_cr_hz"]
            typer.echo(f"model f_CR = {kit.fmt(f_cr and f_cr / 1e3, '.3f')} kHz, Q = {kit.fmt(res['q'], '.1f')}; "
                       f"χ²ᵣ = {kit.fmt(res['chi2_reduced'], '.3g')} "
                       f"(noise σ {kit.fmt(float(np.median(res['noise_sigma'])), '.3g')} per component "
                       f"+ {kit.fmt(100 * float(np.median(res['noise_relative'])), '.2f')} % of the signal)")
            for key in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
                v, ci = res[f"{key}_um"], res[f"{key}_ci_um"]
                typer.echo(f"{key.upper().replace('_', '-'):7s} {kit.fmt(v, '.3f')} µm"
                           + (f"  95% CI [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "")
                           + f"  ({res['point_kinds'][key]})")
        if not res["ok"]:
            raise FitFailed("fit-sweep: the model does not describe the data: " + "; ".join(res["reasons"]))


def _adaptive(inst, loads: list[float], span, tol_um: float, out: Path, as_json: bool, resume: bool,
              report=None) -> None:
    """``acquire --adaptive-tol-um``: the adaptive D-NS search per load (tunes only), written as a
    run folder like a dense run's and resumable like one."""
    from .adaptive import acquire_adaptive

    summary = acquire_adaptive(inst, loads, span, out, tol_um=tol_um, resume=resume, max_points=max(len(span), 5))
    truth = {}
    if summary["truth"]:
        import json

        truth = {t["load_nN"]: t["ns_um"] for t in json.loads(Path(summary["truth"]).read_text())["per_load"]}
    runs = summary["adaptive"]
    for r in runs:
        if r["load_nN"] in truth:
            r["truth_ns_um"] = truth[r["load_nN"]]
        r["dense_positions"] = len(span)
    written = report() if report is not None else None
    if as_json:
        kit.echo_json({**summary, **({"report": str(written)} if written else {})})
        return
    for r in runs:
        ci = r["d_ns_ci_um"]
        typer.echo(f"{r['load_nN']:g} nN: D-NS {kit.fmt(r['d_ns_um'], '.3f')} µm"
                   + (f", CI [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "")
                   + f" after {r['n_positions']} positions (dense sweep: {r['dense_positions']})"
                   + ("" if r["converged"] else "; not converged")
                   + (f"; model truth {r['truth_ns_um']:.3f} µm" if "truth_ns_um" in r else ""))
    typer.echo(f"run folder {summary['run']}" + (f"; model truth in {summary['truth']}" if summary["truth"] else ""))
    if written:
        typer.echo(f"report: {written}")
