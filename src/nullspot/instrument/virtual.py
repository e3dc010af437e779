"""A virtual PFM instrument built on the beam solver, with every physical knob explicit.

- Load → contact stiffness: Hertz, k* = (6 E*² R F)^(1/3) (tip radius R, reduced modulus E*), or a
  user table of (load, k*) pairs interpolated in log–log; isotropic springs through the elastic tip
  cone (m4, Table S1) with a contact dashpot that gives Q of a few hundred as in measured tunes.
- PPLN sample: stripe domains of ±d33 (12 pm/V), a uniform body-electrostatic drive V_AC·(V_DC −
  V_CPD), and an AC lateral apex force (friction modulated by the AC normal force) whose sign
  reverses with the scan direction, so trace and retrace give different D-ESBS (Fig. 3c).
- Detection: interferometric displacement or optical-lever slope (converted to an apparent
  displacement with the static optical-lever calibration) averaged over a Gaussian spot (1/e²
  diameter 4 µm), lock-in output in volts via InvOLS, white detector noise (pm/√Hz over the
  measurement bandwidth), optional slow drift of the contact stiffness with virtual time.
- Laser stage coordinate: position_um = (x − x0)·1e6 with x0 = L − ``stage_origin_from_end_um``,
  so positions run toward the free end like a laser stage; :meth:`truth` reports the model's own
  null spot and blind spots (trace, retrace, average) in that coordinate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..contact import Contact
from ..drive import Drive
from ..errors import ParameterError
from ..nulls import operating_points
from ..probe import Probe, preset
from ..resonance import resonances
from ..solver import BeamModel
from .detection import DETECTIONS, detect, refined_min, refined_zero
from .stage import lever_position_m
from .protocol import DEFAULT_STAGE_RESOLUTION_UM, ImageData, InstrumentError, TuneData


@dataclass(frozen=True)
class VirtualConfig:
    """Physical knobs of :class:`VirtualInstrument` (SI unless the name says otherwise)."""

    probe: Probe = field(default_factory=lambda: preset("multi75e-g"))
    model: str = "m4"
    tip_model: str = "cone-full"
    k2_ratio: float = 1.0
    cone_lateral_stiffness: float = 2e3
    contact_damping: float = 1.5e-4  # N·s/m: Q of a few hundred like measured tunes (Table S1 value gives ~1e4)
    tip_radius_m: float = 150e-9  # a blunted, Pt-coated tip after seasoning
    reduced_modulus_pa: float = 150e9  # Si/Pt tip on LiNbO3 (E ≈ 200 GPa)
    stiffness_table: tuple[tuple[float, float], ...] | None = None  # ((load_nN, k*_N_per_m), ...)
    d33_pm_per_v: float = 12.0  # PPLN
    domain_period_m: float = 5e-6
    ac_voltage: float = 1.0
    bias_offset_v: float = 1.0  # V_DC − V_CPD
    friction_force_n: float = 0.05e-9  # AC lateral apex force amplitude, + trace / − retrace
    image_frequency_hz: float = 30e3
    detection: str = "displacement"
    spot_diameter_um: float = 4.0
    invols_m_per_v: float = 5e-7
    detector_gain: float = 1.0  # volts written = gain · z / InvOLS (the detector's output gain beyond InvOLS)
    noise_pm_per_rthz: float = 0.005  # interferometer noise floor, 5 fm/√Hz
    relative_noise: float = 0.0  # tune noise ∝ the signal: σ per component = ε·|z| (real tunes: ~0.65 %, docs/virtual_instrument.md)
    tune_bandwidth_hz: float = 1000.0
    image_bandwidth_hz: float = 100.0
    stiffness_drift_per_hour: float = 0.0
    stiffness_drift_per_um: float = 0.0  # relative k* change per µm of stage travel (a sweep's drift, resume-safe)
    invols_drift_per_um: float = 0.0  # relative InvOLS change per µm of stage travel (as a real sweep log)
    tune_window_hz: tuple[float, float] | None = None  # a fixed tune window set by the operator
    tune_points: int | None = None
    stage_origin_from_end_um: float | None = None  # default: 35 (displacement) or 115 (slope)
    seconds_per_tune_point: float = 2e-3
    seconds_per_image_line: float = 1.0
    fail_at_step: int | None = None  # testing: raise InstrumentError on this acquisition
    seed: int = 0

    def __post_init__(self) -> None:
        if self.detection not in DETECTIONS:
            raise ParameterError(f"detection must be one of {', '.join(DETECTIONS)}, got {self.detection!r}")
        for name in ("tip_radius_m", "reduced_modulus_pa", "domain_period_m", "ac_voltage", "spot_diameter_um",
                     "invols_m_per_v", "detector_gain", "image_frequency_hz", "tune_bandwidth_hz", "image_bandwidth_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a positive number, got {v!r}")
        if self.noise_pm_per_rthz < 0 or not math.isfinite(self.noise_pm_per_rthz):
            raise ParameterError("noise_pm_per_rthz must be ≥ 0")
        if not (isinstance(self.relative_noise, (int, float)) and 0 <= self.relative_noise < 0.5):
            raise ParameterError(f"relative_noise must be in [0, 0.5), got {self.relative_noise!r}")
        for name in ("stiffness_drift_per_um", "invols_drift_per_um"):
            v = getattr(self, name)
            if not (math.isfinite(v) and abs(v) < 0.05):
                raise ParameterError(f"{name} must be a relative change per µm in (−0.05, 0.05), got {v!r}")
        if self.tune_window_hz is not None and not (0 < self.tune_window_hz[0] < self.tune_window_hz[1]):
            raise ParameterError(f"tune_window_hz must be (low, high) with 0 < low < high, got {self.tune_window_hz!r}")
        if self.tune_points is not None and not (isinstance(self.tune_points, int) and self.tune_points >= 16):
            raise ParameterError(f"tune_points must be an integer ≥ 16, got {self.tune_points!r}")

    @property
    def origin_from_end_um(self) -> float:
        """Distance (µm) of the laser stage's origin from the free end: the given one, else 35 µm (displacement) / 115 µm (slope)."""
        if self.stage_origin_from_end_um is not None:
            return self.stage_origin_from_end_um
        return 35.0 if self.detection == "displacement" else 115.0


#: The realistic preset, calibrated to the real sweep ../shared/data/laser_sweep_1000nN/ (see
#: docs/virtual_instrument.md for where each number comes from).
REALISTIC = {
    "probe_free_resonance_hz": 67.24e3,  # fit-sweep on the shared sample (f_free free; see the doc's caveat)
    "tip_radius_m": 20.2e-9,  # k* = 1.40e3 N/m at 1000 nN (calibrate at f_CR 358.35 kHz, Q 271.7) with E* = 150 GPa
    "contact_damping": 3.88e-5,  # c1 of the same calibration (Q = 271.7)
    "stiffness_drift_per_um": 3.3e-3,  # fit-sweep's per-tune k*: 1321 → 1437 N/m over 25 µm (linear fit of ln k*)
    "invols_drift_per_um": -6.13e-3,  # log invols_m_per_V 5.655e-7 → 4.645e-7 over 29 µm (linear fit)
    "invols_m_per_v": 5.617e-7,  # the same linear fit at position 0
    "detector_gain": 13.2,  # peak 23.0 mV at position 0 against the model's 1.74 mV at gain 1 (d33 12 pm/V, 1 V)
    "noise_pm_per_rthz": 0.0227,  # σ = 1.3e-5 V per component (second differences) → 6.8 pm / gain 13.2, 1 kHz bandwidth
    "relative_noise": 0.0065,  # ε of experiment.noise.tune_noise on the three tunes: 0.64, 0.71, 0.65 %
    "tune_window_hz": (254.12e3, 449.19e3),  # the tunes' window
    "tune_points": 992,  # the notes' SweepPoints
}


def realistic_config(**changes: Any) -> VirtualConfig:
    """The virtual Multi75E-G on PPLN calibrated to the real instrument files (:data:`REALISTIC`)."""
    r = dict(REALISTIC)
    probe = preset("multi75e-g").replace(free_resonance=r.pop("probe_free_resonance_hz"))
    r["tune_window_hz"] = tuple(r["tune_window_hz"])
    return VirtualConfig(**{"probe": probe, **r, **changes})


class VirtualInstrument:
    """Implements :class:`nullspot.instrument.Instrument` with the two-segment beam model.

    Noise is drawn from a stream keyed by (seed, load, position, what is acquired, repeat), not from
    one stream restarted at the seed, so a resumed run writes the files of the uninterrupted one.
    """

    stage_resolution_um: float = DEFAULT_STAGE_RESOLUTION_UM

    def __init__(self, config: VirtualConfig | None = None) -> None:
        self.config = config or VirtualConfig()
        self.load_nn: float | None = None
        self.position_um: float | None = None
        self.clock_s = 0.0
        self.steps = 0

    @property
    def tune_window_hz(self) -> tuple[float, float] | None:
        """The fixed tune window (Hz) of the realistic preset; None: the workflow locates the resonance."""
        return self.config.tune_window_hz

    @property
    def tune_points(self) -> int | None:
        """Points per tune of the realistic preset (992, as the shared files); None: the workflow's own."""
        return self.config.tune_points

    # -- physics knobs -------------------------------------------------------------------------
    def stiffness(self, load_nn: float) -> float:
        """Contact stiffness k* (N/m) at a load (Hertz or the user table), before drift."""
        c = self.config
        if c.stiffness_table:
            tab = np.array(sorted(c.stiffness_table), float)
            return float(np.exp(np.interp(math.log(load_nn), np.log(tab[:, 0]), np.log(tab[:, 1]))))
        return (6 * c.reduced_modulus_pa**2 * c.tip_radius_m * load_nn * 1e-9) ** (1 / 3)

    def contact(self, load_nn: float, drift: bool = True) -> Contact:
        """The :class:`~nullspot.Contact` at ``load_nn`` (Hertz k*), with the configured stiffness drift unless ``drift`` is False."""
        c = self.config
        k = self.stiffness(load_nn)
        if drift:
            k *= 1 + c.stiffness_drift_per_hour * self.clock_s / 3600
            k *= 1 + c.stiffness_drift_per_um * (self.position_um or 0.0)
        return self._contact(k)

    def contact_at(self, load_nn: float, position_um: float) -> Contact:
        """The contact the instrument has with its laser at stage position ``position_um`` (the
        drift along the sweep, ``stiffness_drift_per_um``; no drift with time)."""
        return self._contact(self.stiffness(load_nn) * (1 + self.config.stiffness_drift_per_um * float(position_um)))

    def _contact(self, k: float) -> Contact:
        c = self.config
        return Contact(normal_stiffness=k, lateral_ratio=c.k2_ratio, normal_damping=c.contact_damping,
                       tip_model=c.tip_model, cone_lateral_stiffness=c.cone_lateral_stiffness)

    def x_of(self, position_um: np.ndarray | float) -> np.ndarray:
        """Position along the lever (m from the clamp) of a stage position (µm)."""
        return lever_position_m(self.config.probe.length, self.config.origin_from_end_um, position_um)

    def position_of(self, x_m: float) -> float:
        """Laser stage position (µm) of the lever coordinate ``x_m`` (m from the clamp)."""
        return float((x_m - self.x_of(0.0)) * 1e6)

    def _drives(self) -> dict[str, Drive]:
        c = self.config
        return {"piezo": Drive.piezo(c.d33_pm_per_v * 1e-12 * c.ac_voltage),
                "es": Drive.body_electrostatic(c.ac_voltage, c.bias_offset_v),
                "friction": Drive(tip_lateral_force=c.friction_force_n)}

    def detected(self, contact: Contact, frequencies: np.ndarray, x_centres: np.ndarray) -> dict[str, np.ndarray]:
        """Noiseless detected apparent displacement (m) per drive channel, (frequency, centre)."""
        c = self.config
        return detect(c.probe, contact, c.model, c.detection, c.spot_diameter_um, frequencies, x_centres,
                      self._drives())

    # -- protocol ------------------------------------------------------------------------------
    def _step(self) -> None:
        self.steps += 1
        if self.config.fail_at_step is not None and self.steps == self.config.fail_at_step:
            raise InstrumentError(f"virtual instrument failure injected at step {self.steps}")

    def set_load(self, load_nn: float) -> None:
        """Set the contact load (nN, > 0); the contact stiffness follows from Hertz."""
        if not (isinstance(load_nn, (int, float)) and math.isfinite(load_nn) and load_nn > 0):
            raise ParameterError(f"load must be a positive force in nN, got {load_nn!r}")
        self.load_nn = float(load_nn)

    def move_laser(self, position_um: float) -> None:
        """Move the detection spot to ``position_um`` on the stage; refused off the lever."""
        x = float(self.x_of(position_um))
        if not (math.isfinite(x) and 0.0 <= x <= self.config.probe.length):
            lo = self.position_of(0.0)
            hi = self.position_of(self.config.probe.length)
            raise ParameterError(f"laser position {position_um:g} µm is off the lever (valid {lo:.1f} … {hi:.1f} µm)")
        self.position_um = float(position_um)

    def _require(self) -> None:
        if self.load_nn is None or self.position_um is None:
            raise InstrumentError("set_load and move_laser before acquiring")

    def _noise(self, n: int, bandwidth: float) -> np.ndarray:
        s = self.config.noise_pm_per_rthz * 1e-12 * math.sqrt(bandwidth) / math.sqrt(2)
        rng = self._stream(n, bandwidth)
        return s * (rng.standard_normal(n) + 1j * rng.standard_normal(n))

    def _stream(self, *what) -> np.random.Generator:
        """The noise stream of one acquisition: a function of the seed, the load, the position,
        what is acquired and how often it was acquired before — not of the acquisitions that came
        before it, so a resumed run draws exactly the noise an uninterrupted run draws."""
        import hashlib

        # 9 significant digits: a load that reached the instrument through another unit chain
        # (e.g. setpoint volts × k × InvOLS) differs in the last bit only and gets the same stream
        key = ",".join(format(float(v), ".9g") for v in (self.load_nn, self.position_um, *what))
        self._repeats = getattr(self, "_repeats", {})
        k = self._repeats[key] = self._repeats.get(key, -1) + 1
        digest = hashlib.sha256(f"{key}#{k}".encode()).digest()
        self.rng = np.random.default_rng([self.config.seed, int.from_bytes(digest[:8], "little")])
        return self.rng

    def invols(self) -> float:
        """InvOLS (m/V) at the current laser position (drifting along the sweep)."""
        return self.invols_at(self.position_um or 0.0)

    def invols_at(self, position_um: float) -> float:
        """InvOLS (m/V) with the laser at stage position ``position_um``."""
        c = self.config
        return c.invols_m_per_v * (1 + c.invols_drift_per_um * float(position_um))

    def acquire_tune(self, f_start_hz: float, f_stop_hz: float, points: int, drive_v: float | None = None) -> TuneData:
        """A frequency sweep of the detected response at the current load and laser position (with noise)."""
        self._require()
        if not (0 < f_start_hz < f_stop_hz) or points < 3:
            raise ParameterError("a tune needs 0 < f_start < f_stop and at least 3 points")
        self._step()
        c = self.config
        f = np.linspace(f_start_hz, f_stop_hz, int(points))
        d = self.detected(self.contact(self.load_nn), f, [self.x_of(self.position_um)])
        signal = d["piezo"][:, 0] + d["es"][:, 0]
        z = signal + self._noise(f.size, c.tune_bandwidth_hz)
        if c.relative_noise > 0:  # its own stream: the white noise stays what it was without it
            rng = self._stream(f.size, c.tune_bandwidth_hz, -1)  # -1 tags the relative-noise stream
            z = z + c.relative_noise * signal * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        inv = self.invols()
        v = c.detector_gain * z / inv
        self.clock_s += points * c.seconds_per_tune_point
        meta = {"InvOLS": inv, "DriveAmplitude": c.ac_voltage, "DCBias": c.bias_offset_v,
                "DeflectionSetpointNewtons": self.load_nn * 1e-9, "LaserPositionUm": self.position_um,
                "Detection": c.detection, "Instrument": "nullspot virtual"}
        return TuneData(f, np.abs(v), np.degrees(np.angle(v)), meta)

    def acquire_image(self, scan_size_m: float, lines: int, points: int) -> ImageData:
        """A PFM image of the PPLN domains (trace and retrace layers) at the image frequency."""
        self._require()
        if scan_size_m <= 0 or lines < 2 or points < 8:
            raise ParameterError("an image needs a positive scan size, ≥ 2 lines and ≥ 8 points per line")
        self._step()
        c = self.config
        d = self.detected(self.contact(self.load_nn), [c.image_frequency_hz], [self.x_of(self.position_um)])
        piezo, es, fr = (d[k][0, 0] for k in ("piezo", "es", "friction"))
        xs = (np.arange(points) + 0.5) * scan_size_m / points
        # ±1 stripes; walls smeared over the Hertz contact radius a = (3FR/4E*)^(1/3)
        a = (3 * self.load_nn * 1e-9 * c.tip_radius_m / (4 * c.reduced_modulus_pa)) ** (1 / 3)
        dist = np.arcsin(np.sin(2 * np.pi * xs / c.domain_period_m)) * c.domain_period_m / (2 * np.pi)
        dom = np.tanh(dist / max(a, 0.5 * scan_size_m / points))
        layers = {}
        for scan, sgn in (("Trace", 1.0), ("Retrace", -1.0)):
            sig = dom[None, :] * piezo + es + sgn * fr
            sig = np.broadcast_to(sig, (lines, points)) + self._noise(lines * points, c.image_bandwidth_hz).reshape(lines, points)
            layers[f"Amplitude{scan}"] = np.abs(sig)
            layers[f"Phase{scan}"] = np.degrees(np.angle(sig))
        self.clock_s += lines * 2 * c.seconds_per_image_line
        meta = {"InvOLS": self.invols(), "DriveAmplitude": c.ac_voltage, "DriveFrequency": c.image_frequency_hz,
                "DeflectionSetpointNewtons": self.load_nn * 1e-9, "LaserPositionUm": self.position_um,
                "ScanAngle": 90.0, "Detection": c.detection, "Instrument": "nullspot virtual"}
        return ImageData(layers, float(scan_size_m), meta)

    # -- truth ---------------------------------------------------------------------------------
    def truth(self, load_nn: float, span_um: tuple[float, float]) -> dict[str, Any]:
        """The model's own null spot and blind spots (noiseless, spot-averaged) at a load.

        NS (``ns_um``): the modal zero, the minimum over position of |R|, R the residue of the
        spot-averaged detected response (tune drive: piezo + body ES) at the damped
        eigenfrequency f* (:meth:`modal_null_um`) — what a sweep's resonant peaks measure and
        ``analyze-sweep`` estimates. ``ns_tune_min_um``: the minimum of |detected| at the natural
        frequency instead, which includes the background of the other modes and of the drive
        (4.6 nm from the modal zero at 250 nN, Q ≈ 90; < 1 nm above 1000 nN): no resonance fit
        measures it. ESBS: zeros of
        the domain contrast, i.e. of Re((E ± F)·e^{−i arg P}) for trace (+) and retrace (−), and
        of Re(E·e^{−i arg P}) for their average (friction cancels). Positions in the stage
        coordinate; searched over ``span_um`` widened by 10 µm on each side.

        A contact that drifts along the sweep (``stiffness_drift_per_um`` ≠ 0, e.g. the realistic
        preset ``virtual:real``) differs at every laser position, and a tune or image at position x
        sees the contact state at x. Every point (``ns_um``, ``ns_tune_min_um``, ``esbs_um``,
        ``model_point_*``) is then
        the drift-consistent fixed point: the position x at which the point of the contact state at
        x is x itself — iterated from the point of the undrifted contact (the map contracts by
        ~|∂x/∂ln k*|·drift ≈ 1 % per step for the realistic preset) until it moves < 1e-4 µm. The
        undrifted point can be far off (realistic preset, 1000 nN: NS 28.585 µm, fixed point
        28.283 µm). ``f_cr_hz`` is the package's f_CR, the peak of |z(L/2)| under piezo drive
        (:class:`nullspot.resonance.Resonance`); ``f_cr_pole_hz`` the damped pole's modulus |f*|,
        which an oscillator fitted to the tunes measures (``analyze-load``'s f_CR, a few Hz above
        the peak at Q ≈ 90–300). ``k_star_n_per_m``, ``f_cr_hz``, ``f_cr_pole_hz`` and ``q_factor`` stay those of the undrifted
        contact (the stage position 0, where the preset is calibrated); ``k_star_at_ns_n_per_m``
        and ``f_cr_at_ns_hz`` are those of the contact at the null. The drift with time
        (``stiffness_drift_per_hour``) is not part of the truth.
        """
        c = self.config
        contact = self.contact(load_nn, drift=False)
        res = resonances(BeamModel(c.probe, contact, c.model))[0]
        lo, hi = span_um[0] - 10.0, span_um[1] + 10.0
        pts = self._points(contact, lo, hi)
        if c.stiffness_drift_per_um:
            for name, (value, flag) in list(pts.items()):
                if value is not None and flag is not False and flag not in ("none", "boundary"):
                    pts[name] = (self._fixed_point(load_nn, name, value, lo, hi), flag)
        ns_pos, inside = pts["ns"]
        at_ns = self.contact_at(load_nn, ns_pos) if c.stiffness_drift_per_um else contact
        return {"load_nN": load_nn, "k_star_n_per_m": contact.normal_stiffness, "f_cr_hz": res.frequency,
                "f_cr_pole_hz": abs(res.complex_frequency),
                "q_factor": res.q_factor, "detection": c.detection,
                "k_star_at_ns_n_per_m": at_ns.normal_stiffness,
                "f_cr_at_ns_hz": res.frequency if at_ns is contact
                else resonances(BeamModel(c.probe, at_ns, c.model))[0].frequency,
                "ns_um": ns_pos, "ns_inside_search": inside, "ns_tune_min_um": pts["ns_tune_min"][0],
                "esbs_um": {k: pts[k][0] for k in ("trace", "retrace", "average")},
                "model_point_ns_um": pts["model_ns"][0], "model_point_ns_kind": pts["model_ns"][1],
                "model_point_esbs_um": pts["model_esbs"][0], "model_point_esbs_kind": pts["model_esbs"][1]}

    def _fixed_point(self, load_nn: float, name: str, x: float, lo: float, hi: float) -> float:
        """The position x with ``_points(contact at x)[name]`` = x (see :meth:`truth`), from ``x``
        (the same search window every step); raises when it does not settle within 20 steps."""
        for _ in range(20):
            contact = self.contact_at(load_nn, x)
            new = (self.modal_null_um(contact, x) if name == "ns" else
                   self._points(contact, lo, hi, only="ns" if name == "ns_tune_min" else name)[name][0])
            if new is None:
                raise InstrumentError(f"truth: the {name} point vanishes with the drifted contact at {x:g} µm")
            if abs(new - x) < 1e-4:
                return float(new)
            x = new
        raise InstrumentError(f"truth: the drift-consistent {name} point does not settle (last {x:g} µm)")

    def modal_null_um(self, contact: Contact, guess_um: float) -> float:
        """The modal zero (stage µm) of one contact state: the position of the minimum of |R(x)|, R
        the residue of the spot-averaged detected response (piezo + body ES, as in a tune) at the
        damped eigenfrequency f*, searched within ±1.5 µm of ``guess_um`` (re-centred when the
        minimum sits on an end).

        R = (1/2πi)∮ z df on a circle of radius 0.3·Im f* round f* (16-point trapezoid, spectrally
        accurate); the background of the other modes and of the drive has no pole there and drops
        out. The spot and the slope calibration are those of :func:`~.detection.detect` (which
        takes real frequencies only); |R| on 121 positions, a cubic spline, its minimum on a
        0.1 nm grid."""
        from scipy.interpolate import CubicSpline

        from ..studies.sensitivity import obd_calibration
        from .detection import _spot_samples

        c = self.config
        fs = resonances(BeamModel(c.probe, contact, c.model))[0].complex_frequency
        ring = 0.3 * abs(fs.imag) * np.exp(2j * np.pi * np.arange(16) / 16)
        drives = self._drives()
        amps = np.array([drives["piezo"].amplitudes(), drives["es"].amplitudes()])
        bm = BeamModel(c.probe, contact, c.model, 1.0)
        guess = float(guess_um)
        for _ in range(4):
            pos = np.linspace(guess - 1.5, guess + 1.5, 121)
            xc = np.clip(self.x_of(pos), 0.0, c.probe.length)
            offs, flat, w = _spot_samples(c.probe, c.spot_diameter_um, xc)
            slope = c.detection == "slope"
            fld = bm.fields(2 * np.pi * (fs + ring), flat, amps, orders=(0, 1) if slope else (0,))
            sig = fld[1] * obd_calibration(c.probe, xc).repeat(offs.size)[None, None, :] if slope else fld[0]
            z = np.einsum("fcxo,xo->fx", sig.reshape(ring.size, 2, xc.size, offs.size), w)
            R = (z * ring[:, None]).mean(axis=0)
            fine = np.linspace(pos[0], pos[-1], 30001)
            k = int(np.argmin(np.abs(CubicSpline(pos, R.real)(fine) + 1j * CubicSpline(pos, R.imag)(fine))))
            if 0 < k < fine.size - 1:
                break
            guess = float(fine[k])
        return float(fine[k])

    def _points(self, contact: Contact, lo_um: float, hi_um: float, *, only: str | None = None) -> dict[str, tuple]:
        """The truth's points of one contact state, searched over stage positions lo_um…hi_um
        (1201 grid points, then polished): ``{"ns": (µm, inside the search), "ns_tune_min": (µm,
        inside the search),
        "trace"/"retrace"/"average": (µm or None, None), "model_ns"/"model_esbs": (µm or None,
        kind)}``; ``only``: just that one."""
        c = self.config
        x_lo, x_hi = max(self.x_of(lo_um), 0.0), min(self.x_of(hi_um), c.probe.length)
        xs = np.linspace(x_lo, x_hi, 1201)
        pos = (xs - self.x_of(0.0)) * 1e6
        drives = self._drives()
        out: dict[str, tuple] = {}

        def at(p_um, f):
            return detect(c.probe, contact, c.model, c.detection, c.spot_diameter_um, [f], [self.x_of(p_um)], drives)

        if only in (None, "ns"):
            f_nat = resonances(BeamModel(c.probe, contact, c.model))[0].natural_frequency  # |ω*|/2π if overdamped
            on = self.detected(contact, [f_nat], xs)
            tune = np.abs(on["piezo"][0] + on["es"][0])
            i = int(np.argmin(tune))
            ns = refined_min(lambda p_: float(np.abs(sum(v[0, 0] for k, v in at(p_, f_nat).items()
                                                         if k in ("piezo", "es")))), pos, tune)
            inside = bool(0 < i < xs.size - 1)
            out["ns_tune_min"] = (ns, inside)
            out["ns"] = (self.modal_null_um(contact, ns), inside)
        if only in (None, "trace", "retrace", "average"):
            q = self.detected(contact, [c.image_frequency_hz], xs)
            ref = np.exp(-1j * np.angle(np.mean(q["piezo"][0])))

            def contrast(sign):
                def g(p_):
                    d = at(p_, c.image_frequency_hz)
                    return float(((d["es"][0, 0] + sign * d["friction"][0, 0]) * ref).real)
                return g

            for name, sgn in (("trace", 1.0), ("retrace", -1.0), ("average", 0.0)):
                if only in (None, name):
                    out[name] = (refined_zero(contrast(sgn), pos, ((q["es"][0] + sgn * q["friction"][0]) * ref).real),
                                 None)
        if only in (None, "model_ns", "model_esbs"):
            ops = operating_points(c.probe, contact, c.model, quasistatic_hz=c.image_frequency_hz)
            points = {"model_ns": ops.d_ns if c.detection == "displacement" else ops.s_ns,
                      "model_esbs": ops.d_esbs if c.detection == "displacement" else ops.s_esbs}
            for name, pt in points.items():
                out[name] = (self.position_of(pt.x_over_l * c.probe.length) if pt.kind != "none" else None, pt.kind)
        return out

    def sweep_spectrogram(self, load_nn: float, positions_um, window_hz: tuple[float, float] | None = None,
                          points: int | None = None):
        """Tunes at ``positions_um`` (one load) stacked straight into a spectrogram in metres (through each
        tune's InvOLS), without writing files: the input of fit-sweep for simulation studies."""
        import xarray as xr

        from ..experiment import spectrogram

        c = self.config
        f_lo, f_hi = window_hz or c.tune_window_hz or (250e3, 450e3)
        n = points or c.tune_points or 992
        self.set_load(load_nn)
        tunes, inv = [], []
        for p in positions_um:
            self.move_laser(float(p))
            t = self.acquire_tune(f_lo, f_hi, n)
            tunes.append(xr.Dataset({"amplitude": ("frequency", t.amplitude_v / c.detector_gain, {"units": "V"}),
                                     "phase": ("frequency", t.phase_deg)}, coords={"frequency": t.frequency_hz}))
            inv.append(t.metadata["InvOLS"])
        return spectrogram(tunes, np.asarray(positions_um, float), invols_m_per_v=np.asarray(inv), to_metres=True)

    def with_config(self, **changes: Any) -> "VirtualInstrument":
        """A new virtual instrument with some :class:`VirtualConfig` fields changed."""
        return VirtualInstrument(replace(self.config, **changes))
