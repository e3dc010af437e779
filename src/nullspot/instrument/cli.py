"""``nullspot acquire``: run the automated load × position workflow on an instrument."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from ..errors import ParameterError


def _list(text: str, option: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(f"{option} must be comma-separated numbers, got {text!r}") from None
    if not vals:
        raise ParameterError(f"{option} is empty")
    return vals


def _range(text: str, option: str) -> np.ndarray:
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        a, b, s = (float(p) for p in parts)
    except ValueError:
        raise ParameterError(f"{option} must be START:STOP:STEP in µm (STOP excluded), got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(s)) or s <= 0 or b <= a:
        raise ParameterError(f"{option} needs START < STOP and STEP > 0, got {text!r}")
    return np.arange(a, b - 1e-9 * abs(s), s)


def register(app: typer.Typer) -> None:
    @app.command("acquire")
    def acquire_cmd(
        instrument: str = typer.Option("virtual", "--instrument", help="Instrument driver (only 'virtual' ships)."),
        loads: str = typer.Option("250,750,1250,1750", "--loads", help="Comma-separated loads, nN."),
        positions: str = typer.Option("0:30:1", "--positions", help="Laser stage positions START:STOP:STEP, µm."),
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
        quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Tunes and PFM images at every load × laser position, as an Asylum run folder."""
        from .virtual import VirtualConfig, VirtualInstrument
        from .workflow import acquire

        if instrument != "virtual":
            raise ParameterError(f"unknown instrument {instrument!r}: only 'virtual' ships; real drivers implement "
                                 "nullspot.instrument.Instrument")
        cfg = VirtualConfig(detection=detection, seed=seed, tip_radius_m=tip_radius_nm * 1e-9,
                            reduced_modulus_pa=reduced_modulus_gpa * 1e9, friction_force_n=friction_nn * 1e-9,
                            noise_pm_per_rthz=noise_fm * 1e-3, spot_diameter_um=spot_um,
                            stiffness_drift_per_hour=drift, fail_at_step=fail_at_step)
        if adaptive_tol_um is not None:
            from .adaptive import adaptive_d_ns

            span = _range(positions, "--positions")
            out.mkdir(parents=True, exist_ok=True)
            inst = VirtualInstrument(cfg)
            runs = []
            for load in _list(loads, "--loads"):
                folder = out / f"L{int(round(load))}nN"
                folder.mkdir(exist_ok=True)
                r = adaptive_d_ns(inst, load, (float(span[0]), float(span[-1])), tol_um=adaptive_tol_um,
                                  max_points=max(len(span), 5), folder=folder)
                r["truth_ns_um"] = inst.truth(load, (float(span[0]), float(span[-1])))["ns_um"]
                r["dense_positions"] = len(span)
                runs.append(r)
            if as_json:
                typer.echo(json.dumps({"adaptive": runs}))
            else:
                for r in runs:
                    ci = r["d_ns_ci_um"]
                    typer.echo(f"{r['load_nN']:g} nN: D-NS {r['d_ns_um']:.3f} µm, CI [{ci[0]:.3f}, {ci[1]:.3f}] after "
                               f"{r['n_positions']} positions (dense sweep: {r['dense_positions']}); "
                               f"model truth {r['truth_ns_um']:.3f} µm")
            return
        summary = acquire(VirtualInstrument(cfg), _list(loads, "--loads"), _range(positions, "--positions"), out,
                          resume=resume, progress=not quiet and not as_json)
        if as_json:
            typer.echo(json.dumps(summary))
        else:
            typer.echo(f"acquired {summary['acquired']} positions × loads into {summary['run']}"
                       + (f"; model truth in {summary['truth']}" if summary["truth"] else ""))


def register_fits(app: typer.Typer) -> None:
    @app.command("calibrate")
    def calibrate_cmd(
        f1_khz: float = typer.Option(..., "--f1-khz", help="Measured first free resonance, kHz."),
        f2_khz: Optional[float] = typer.Option(None, "--f2-khz", help="Second free resonance, kHz (→ tip mass)."),
        q1: Optional[float] = typer.Option(None, "--q1", help="Q of the first free mode (→ air damping)."),
        q2: Optional[float] = typer.Option(None, "--q2", help="Q of the second free mode (consistency check)."),
        fcr_khz: Optional[float] = typer.Option(None, "--fcr-khz", help="Measured contact resonance, kHz (→ k1)."),
        qcr: Optional[float] = typer.Option(None, "--qcr", help="Q of the contact resonance (→ c1)."),
        k2_ratio: float = typer.Option(1.0, "--k2-ratio", help="k2/k1 assumed for the contact."),
        probe: Optional[str] = typer.Option(None, "--probe", help="Built-in probe (default multi75e-g)."),
        probe_file: Optional[Path] = typer.Option(None, "--probe-file", help="Probe TOML file."),
        out: Optional[Path] = typer.Option(None, "--out", help="Write the calibrated probe as TOML."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Lever mass, tip mass, air damping, k1 and c1 from measured resonances."""
        from ..cli import _probe
        from ..probe import dump_probe
        from .calibrate import calibrate_contact, calibrate_free

        pr = _probe(probe, probe_file)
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
            out.write_text(dump_probe(cal.replace(name=f"{cal.name}-calibrated")))
            result["probe_file"] = str(out)
        if as_json:
            typer.echo(json.dumps({k: (float(v) if isinstance(v, (np.floating, float)) else v) for k, v in result.items()}))
        else:
            for k, v in result.items():
                typer.echo(f"{k:22s} {v:.6g}" if isinstance(v, (float, np.floating)) else f"{k:22s} {v}")

    @app.command("fit-sweep")
    def fit_sweep_cmd(
        paths: list[Path] = typer.Argument(..., help="Tune files or a folder."),
        log: Optional[Path] = typer.Option(None, "--log", help="Laser-sweep log CSV (default: found in the folder)."),
        probe: Optional[str] = typer.Option(None, "--probe", help="Built-in probe (default multi75e-g)."),
        probe_file: Optional[Path] = typer.Option(None, "--probe-file", help="Probe TOML file."),
        detection: str = typer.Option("displacement", "--detection", help="displacement | slope."),
        origin_from_end_um: float = typer.Option(35.0, "--origin-from-end-um",
                                                 help="First guess: distance of stage position 0 from the free end, µm."),
        free: str = typer.Option("", "--free", help="Extra fit parameters, comma-separated: kcone,tilt,setback."),
        spot_um: float = typer.Option(4.0, "--spot-um", help="Laser spot 1/e² diameter, µm."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Fit k*, c1, stage origin (and optionally k_cone, tilt, setback) to a spectrogram; predict NS/ESBS."""
        from ..cli import _probe
        from ..experiment import spectrogram_from_files
        from ..experiment.io import find_log
        from .fit import fit_sweep

        pr = _probe(probe, probe_file)
        if log is None and len(paths) == 1 and paths[0].is_dir():
            log = find_log(paths[0])
        spec, _ = spectrogram_from_files([str(p) for p in paths], log=log)
        names = tuple(n.strip() for n in free.split(",") if n.strip())
        res = fit_sweep(spec, pr, detection=detection, origin_from_end_um=origin_from_end_um, free=names,
                        spot_diameter_um=spot_um).to_dict()
        if as_json:
            typer.echo(json.dumps(res))
            return
        for n, v in res["parameters"].items():
            typer.echo(f"{n:8s} {v['value']:.6g} ± {v['stderr']:.2g}")
        typer.echo(f"k* = {res['k_star_n_per_m']:.4g} N/m, f_CR = {res['f_cr_hz'] / 1e3:.3f} kHz")
        for key, lab in (("ns", "null spot"), ("esbs", "blind spot")):
            ci = res[f"{key}_ci_um"]
            typer.echo(f"{lab:10s} {res[f'{key}_um']:.3f} µm" + (f"  95% CI [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else ""))
