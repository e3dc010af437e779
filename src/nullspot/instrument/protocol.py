"""The instrument protocol every driver implements (virtual, replay, Asylum/Igor, a lab's own).

Four calls: ``set_load`` writes the deflection setpoint (nN → V via InvOLS and k) and waits for the
feedback to settle; ``move_laser`` drives the interferometer / OBD laser stage to a position in µm
along the lever (the stage's own coordinate); ``acquire_tune`` runs a drive-frequency sweep with the
tip in contact and returns the lock-in amplitude (V) and phase (deg); ``acquire_image`` scans a PFM
image and returns its trace/retrace layers (AmplitudeTrace, PhaseRetrace, …). Anything the vendor
reports (InvOLS, drive amplitude, setpoint) goes into ``metadata``; the workflow stores it in the
file notes and the sweep log. When the instrument saved its own file (an Asylum Igor-text tune, an
.ibw frame) it names it in ``source_file`` and the workflow copies that file into the run folder
instead of writing one from the arrays.

One attribute: ``stage_resolution_um``, the smallest laser-stage step the instrument resolves
(µm; 0.1 by default), which bounds how finely an adaptive search may place positions.

Optional: ``check_position(position_um)`` raises the error ``move_laser`` would raise, without
moving (the workflow validates every position of a run with it before anything moves), and
``close()`` / the context-manager protocol for drivers that hold hardware.
Drivers are found through the entry-point group ``nullspot.instruments`` (see
:mod:`nullspot.instrument.registry`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import NullspotError


class InstrumentError(NullspotError, RuntimeError):
    """The instrument failed or refused a command."""


DEFAULT_STAGE_RESOLUTION_UM = 0.1  # laser-stage step (µm) assumed when an instrument does not say


@dataclass(frozen=True)
class TuneData:
    """A drive-frequency sweep at one laser position: frequency (Hz), amplitude (V), phase (deg)."""

    frequency_hz: np.ndarray
    amplitude_v: np.ndarray
    phase_deg: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    source_file: Path | None = None  # the instrument's own saved tune file, if it wrote one


@dataclass(frozen=True)
class ImageData:
    """A PFM image: layers (rows = slow scan) e.g. AmplitudeTrace (m), PhaseTrace (deg), ..."""

    layers: dict[str, np.ndarray]
    scan_size_m: float
    metadata: dict[str, Any] = field(default_factory=dict)
    source_file: Path | None = None  # the instrument's own saved image file (.ibw), if it wrote one


@runtime_checkable
class Instrument(Protocol):
    """What the automated workflow needs from a microscope.

    Subclass it explicitly to inherit the ``stage_resolution_um`` default; a class that only
    matches it structurally must define the attribute itself.
    """

    stage_resolution_um: float = DEFAULT_STAGE_RESOLUTION_UM

    def set_load(self, load_nn: float) -> None:
        """Apply a normal load (nN) and let the contact settle."""

    def move_laser(self, position_um: float) -> None:
        """Move the detection laser to ``position_um`` along the lever (stage coordinate)."""

    def acquire_tune(self, f_start_hz: float, f_stop_hz: float, points: int, drive_v: float) -> TuneData:
        """Electrically driven frequency sweep through the contact resonance."""

    def acquire_image(self, scan_size_m: float, lines: int, points: int) -> ImageData:
        """Quasistatic PFM image (trace and retrace) across oppositely polarised domains."""


def reachable_position(inst: object, position_um: float, taken: Sequence[float],
                       span_um: tuple[float, float], *, side: int = 1) -> float | None:
    """The position nearest to ``position_um`` inside ``span_um`` where ``inst`` can measure and
    nothing in ``taken`` was measured yet, or None when no such position is left.

    Instruments with a finite set of positions (a replay: ``positions_um``) offer those; others
    the stage grid ``lo + k·stage_resolution_um`` of the span, so no step is finer than the stage
    resolves and no position is taken twice (positions within half a step count as the same).
    Between two equally near candidates the one on ``side`` (+1: higher, −1: lower) wins.
    """
    lo, hi = (float(v) for v in span_um)
    offered = getattr(inst, "positions_um", None)
    if offered is not None:
        candidates = np.array([float(p) for p in offered if lo <= float(p) <= hi], float)
        same = 1e-9
    else:
        res = float(getattr(inst, "stage_resolution_um", DEFAULT_STAGE_RESOLUTION_UM))
        if not (math.isfinite(res) and res > 0):
            raise InstrumentError(f"the instrument's stage_resolution_um must be a positive number, got {res!r}")
        candidates = lo + res * np.arange(int(math.floor((hi - lo) / res + 1e-9)) + 1)
        same = 0.5 * res
    taken = np.asarray(list(taken), float)
    if taken.size:
        candidates = candidates[np.all(np.abs(candidates[:, None] - taken[None, :]) > same, axis=1)]
    if candidates.size == 0:
        return None
    d = np.abs(candidates - float(position_um))
    best = np.flatnonzero(d <= d.min() + 1e-9 * max(1.0, abs(float(position_um))))
    return float(candidates[best[-1] if side > 0 else best[0]])
