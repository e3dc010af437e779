"""Synthetic instrument files from the solver (known truth) for tests, examples and benchmarks.

Positions: ``position_um = (x − x0)·1e6`` with ``x0 = L − span_to_end_um`` by default, i.e. the
positions run toward the free end like a laser stage; the truth is mapped the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

import nullspot as ns

from .io import write_ibw, write_log, write_tune
from .roots import first_zero

__all__ = ["SyntheticSweep", "SyntheticImages", "synthetic_sweep", "synthetic_images",
           "default_contact"]


def default_contact(k: float = 1e4, damping: float = 6e-4) -> "ns.Contact":
    """Elastic-tip (cone-full) isotropic contact with damping giving Q of a few hundred."""
    return ns.Contact(normal_stiffness=k, lateral_ratio=1.0, normal_damping=damping,
                      tip_model="cone-full")


def _stage(folder, probe, contact, positions_um, x0_m):
    """Defaults shared by the generators: Multi75E-G, :func:`default_contact`, positions 0…29 µm
    ending 1 µm before the free end (``x0_m`` = lever coordinate of position 0), folder created."""
    probe = probe or ns.preset("multi75e-g")
    contact = contact or default_contact()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    pos = np.asarray(np.arange(0.0, 30.0, 1.0) if positions_um is None else positions_um, float)
    if x0_m is None:
        x0_m = probe.length - (pos.max() + 1.0) * 1e-6
    return probe, contact, folder, pos, x0_m


@dataclass
class SyntheticSweep:
    paths: list[Path]
    log: Path | None
    positions_um: np.ndarray
    d_ns_um: float  # core's D-NS mapped to the positions' coordinate
    f_cr_hz: float
    q_factor: float
    x0_m: float


def synthetic_sweep(
    folder: str | Path,
    *,
    probe: "ns.Probe | None" = None,
    contact: "ns.Contact | None" = None,
    positions_um: Sequence[float] | None = None,
    x0_m: float | None = None,
    n_freq: int = 1000,
    half_window_hz: float = 60e3,
    noise: float = 0.02,
    gain_v_per_m: float = 2e6,
    phase_offset_deg: float = 130.0,
    conjugate: bool = True,
    load_nn: float = 1000.0,
    seed: int = 0,
    write_log_file: bool = True,
    model: str = "m4",
    es_ratio: float = 0.3,
) -> SyntheticSweep:
    """Write one tune per position (Igor text, CR) plus a sweep log; return the files and truth.

    ``noise``: complex Gaussian noise, relative to the median |response| of each tune (the
    background level; the real sample has ≈2–3 %). The signal is the displacement z in volts
    (``gain_v_per_m``), with an instrument phase offset and (``conjugate``) the Asylum phase sign.
    ``es_ratio`` scales a body-electrostatic drive added to the piezo drive (electrical drive).
    """
    probe, contact, folder, pos, x0_m = _stage(folder, probe, contact, positions_um, x0_m)
    x = x0_m + pos * 1e-6
    ops = ns.operating_points(probe, contact, model)
    fr = ops.resonance.frequency
    f = np.linspace(fr - half_window_hz, fr + 1.2 * half_window_hz, n_freq)
    drive = ns.Drive.piezo(3e-12)
    if es_ratio:
        drive = drive + ns.Drive.body_electrostatic(ac_voltage=es_ratio, potential_difference=1.0)
    z = ns.solve(probe, contact, drive, f, x, model=model, orders=(0,))["z"].values  # (F, X)
    rng = np.random.default_rng(seed)
    paths = []
    rows = []
    invols = 1.0 / gain_v_per_m
    for k, p in enumerate(pos):
        h = z[:, k] * gain_v_per_m * np.exp(1j * math.radians(phase_offset_deg))
        if conjugate:
            h = np.conj(h)
        level = np.median(np.abs(h))
        h = h + noise * level / math.sqrt(2) * (rng.standard_normal(f.size)
                                                + 1j * rng.standard_normal(f.size))
        amp = np.abs(h)
        ph = np.degrees(np.angle(h)) % 360.0 - 90.0  # Asylum-like wrapped range
        name = f"Tune_Synth_X{int(round(p * 1000)):03d}_DCp0p000V_L{int(load_nn)}nN_{k:04d}.txt"
        note = {"InvOLS": invols, "DriveFrequency": fr, "SweepWidth": f[-1] - f[0],
                "SweepPoints": n_freq, "DeflectionSetpointNewtons": load_nn * 1e-9,
                "ImagingMode": 3, "Comment": "synthetic (nullspot solver)"}
        paths.append(write_tune(folder / name, f, amp, ph, note=note))
        rows.append({"position_x_um": p, "dc_bias_V": 0.0, "load_nN": load_nn, "setpoint_V": 1.0,
                     "invols_m_per_V": invols, "resonance_freq_Hz": f[0], "q_factor": 0.0,
                     "image_path": f"C:\\data\\Image{k:04d}.ibw", "timestamp": "2026-01-01 00:00:00"})
    log = write_log(folder / f"LaserSweep_log_L{int(load_nn)}nN.csv", rows) if write_log_file else None
    d_ns = (ops.d_ns.x_over_l * probe.length - x0_m) * 1e6
    return SyntheticSweep(paths, log, pos, float(d_ns), fr, ops.resonance.q_factor, x0_m)


@dataclass
class SyntheticImages:
    paths: list[Path]
    positions_um: np.ndarray
    d_esbs_um: dict  # truth: trace, retrace, average (positions' coordinate)
    amplitude_pm: float  # piezo signal at the average D-ESBS
    gradient_pm_per_um: float  # d(contrast)/dx of the average contrast at its zero
    mask: np.ndarray  # True = domain A


def _zero(x, y) -> float:
    z = first_zero(x, y)
    return math.nan if z is None else z


def synthetic_images(
    folder: str | Path,
    *,
    probe: "ns.Probe | None" = None,
    contact: "ns.Contact | None" = None,
    positions_um: Sequence[float] | None = None,
    x0_m: float | None = None,
    frequency_hz: float = 30e3,
    piezo_pm: float = 5.0,
    es_scale: float = 12.0,
    friction_nn: float = 1.0,
    noise_pm: float = 1.0,
    shape: tuple[int, int] = (32, 128),
    scan_size_m: float = 10e-6,
    phase_offset_deg: float = 40.0,
    seed: int = 0,
    model: str = "m4",
) -> SyntheticImages:
    """Write one .ibw per position with AmplitudeTrace/Retrace and PhaseTrace/Retrace layers.

    Signal of domain σ = ±1: σ·P(x) + E(x) ± F(x) (trace +, retrace −), where P is the piezo
    (d1 = ``piezo_pm``) response, E the body-electrostatic one (V_AC·ΔV = ``es_scale`` V²) and F
    a scan-direction-reversing tip force (``friction_nn``, the friction offset), all from the
    solver at the quasistatic ``frequency_hz``. The defaults give ≈5 pm signal and ≈2 %/µm
    contrast gradient, like the paper's Adama probe at 250 nN. Stripe domains along the slow
    axis, ≈2-px walls, complex noise ``noise_pm`` per pixel. Truth: zeros of E ± F and of E.
    """
    probe, contact, folder, pos, x0_m = _stage(folder, probe, contact, positions_um, x0_m)
    fine_pos = np.arange(pos.min() - 5, pos.max() + 5.0001, 0.01)
    fine_pos = fine_pos[(x0_m + fine_pos * 1e-6 >= 0) & (x0_m + fine_pos * 1e-6 <= probe.length)]

    def channels(pp):
        x = x0_m + np.asarray(pp) * 1e-6
        d = (ns.Drive.piezo(piezo_pm * 1e-12)
             + ns.Drive.body_electrostatic(ac_voltage=es_scale, potential_difference=1.0)
             + ns.Drive(tip_force=friction_nn * 1e-9))
        zz = ns.solve(probe, contact, d, [frequency_hz], x, model=model, orders=(0,), by_channel=True)
        zc = zz["z"].values[0]  # (channel, X)
        names = list(zz["channel"].values)
        return (zc[names.index("d1")], zc[names.index("electrostatic")], zc[names.index("f0")])

    Pf, Ef, Ff = channels(fine_pos)
    ref = np.exp(-1j * np.angle(np.mean(Pf)))
    truth = {"trace": _zero(fine_pos, ((Ef + Ff) * ref).real),
             "retrace": _zero(fine_pos, ((Ef - Ff) * ref).real),
             "average": _zero(fine_pos, (Ef * ref).real)}
    xa = truth["average"]
    P_at = float(np.interp(xa, fine_pos, (Pf * ref).real)) * 1e12
    dE = np.gradient((2 * Ef * ref).real, fine_pos) * 1e12
    g_at = float(np.interp(xa, fine_pos, dE))
    P, E, F = channels(pos)
    ny, nx = shape
    xx = np.arange(nx)
    period = nx / 2
    # domain A where sin > 0 (two periods); tanh wall profile 2 px wide
    prof = np.tanh(np.sin(2 * np.pi * (xx + 0.5 + 0.25 * period) / period) / 0.1)  # walls between pixels
    dom = np.broadcast_to(prof, (ny, nx))
    mask = dom > 0
    rng = np.random.default_rng(seed)
    paths = []
    rot = np.exp(1j * np.radians(phase_offset_deg))
    for k, p in enumerate(pos):
        layers = {}
        for scan, sgn in (("Trace", 1.0), ("Retrace", -1.0)):
            sig = (dom * P[k] + E[k] + sgn * F[k]) * rot
            sig = sig + noise_pm * 1e-12 / math.sqrt(2) * (rng.standard_normal((ny, nx))
                                                           + 1j * rng.standard_normal((ny, nx)))
            layers[f"Amplitude{scan}"] = np.abs(sig)
            layers[f"Phase{scan}"] = np.degrees(np.angle(sig))
        layers = {k2: layers[k2] for k2 in ("AmplitudeTrace", "AmplitudeRetrace", "PhaseTrace",
                                            "PhaseRetrace")}
        name = f"PFM_X{int(round(p * 1000)):03d}_L1000nN_{k:04d}.ibw"
        paths.append(write_ibw(folder / name, layers, scan_size_m=scan_size_m,
                               note={"ScanRate": 1.0, "DriveFrequency": frequency_hz}))
    return SyntheticImages(paths, pos, truth, P_at, g_at, mask)
