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
        summary = acquire(VirtualInstrument(cfg), _list(loads, "--loads"), _range(positions, "--positions"), out,
                          resume=resume, progress=not quiet and not as_json)
        if as_json:
            typer.echo(json.dumps(summary))
        else:
            typer.echo(f"acquired {summary['acquired']} positions × loads into {summary['run']}"
                       + (f"; model truth in {summary['truth']}" if summary["truth"] else ""))
