"""The instrument protocol a real driver implements.

An Asylum/Igor driver plugs in by implementing these four calls on top of the vendor's scripting
interface (the paper used AEcroscopy from Python): ``set_load`` writes the deflection setpoint
(nN → V via InvOLS and k) and waits for the feedback to settle; ``move_laser`` drives the
interferometer / OBD laser stage to a position in µm along the lever (the stage's own
coordinate); ``acquire_tune`` runs a drive-frequency sweep with the tip in contact and returns the
lock-in amplitude (V) and phase (deg); ``acquire_image`` scans a PFM image and returns the
AmplitudeTrace/Retrace and PhaseTrace/Retrace layers. Anything the vendor reports (InvOLS, drive
amplitude, setpoint) goes into ``metadata``; the workflow stores it in the file notes and the
sweep log. nullspot ships no vendor driver.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import NullspotError


class InstrumentError(NullspotError, RuntimeError):
    """The instrument failed or refused a command."""


@dataclass(frozen=True)
class TuneData:
    """A drive-frequency sweep at one laser position: frequency (Hz), amplitude (V), phase (deg)."""

    frequency_hz: np.ndarray
    amplitude_v: np.ndarray
    phase_deg: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ImageData:
    """A PFM image: layers (rows = slow scan) e.g. AmplitudeTrace (m), PhaseTrace (deg), ..."""

    layers: dict[str, np.ndarray]
    scan_size_m: float
    metadata: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Instrument(Protocol):
    """What the automated workflow needs from a microscope."""

    def set_load(self, load_nn: float) -> None:
        """Apply a normal load (nN) and let the contact settle."""

    def move_laser(self, position_um: float) -> None:
        """Move the detection laser to ``position_um`` along the lever (stage coordinate)."""

    def acquire_tune(self, f_start_hz: float, f_stop_hz: float, points: int, drive_v: float) -> TuneData:
        """Electrically driven frequency sweep through the contact resonance."""

    def acquire_image(self, scan_size_m: float, lines: int, points: int) -> ImageData:
        """Quasistatic PFM image (trace and retrace) across oppositely polarised domains."""
