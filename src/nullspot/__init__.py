"""nullspot: quantitative PFM from the mechanics of the AFM probe.

Data flow: :class:`Probe` + :class:`Contact` + :class:`Drive` -> :class:`BeamModel` (closed-form
two-segment solver, models m1–m4) -> :func:`solve` (labelled fields) -> observables
(:func:`contact_resonance`, :func:`operating_points`).

The public names below are loaded on first use (PEP 562), so ``import nullspot`` — and the
``nullspot`` command line — stay fast: ``nullspot.solve`` brings in xarray only when touched.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._lazy import lazy_exports
from ._lazy_dask import install as _install_lazy_dask
from ._version import __version__

_install_lazy_dask()  # xarray's first Dataset would import dask.array (0.4 s CPU) to check for dask arrays

#: public name -> submodule that defines it
_LAZY = {
    "Contact": "contact",
    "CHANNELS": "drive", "Drive": "drive",
    "NullspotError": "errors", "ParameterError": "errors",
    "FrequencyRangeError": "solver", "ResonanceNotFoundError": "resonance",
    "NullPoint": "nulls", "OperatingPoints": "nulls", "operating_points": "nulls", "operating_points_batch": "nulls",
    "BETA1_L": "probe", "Probe": "probe", "dump_probe": "probe", "load_probe": "probe", "preset": "probe",
    "Resonance": "resonance", "eigenfrequencies": "resonance", "resonances": "resonance",
    "solve": "response",
    "MODELS": "solver", "BeamModel": "solver",
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from .contact import Contact
    from .drive import CHANNELS, Drive
    from .errors import NullspotError, ParameterError
    from .nulls import NullPoint, OperatingPoints, operating_points, operating_points_batch
    from .probe import BETA1_L, Probe, dump_probe, load_probe, preset
    from .resonance import Resonance, ResonanceNotFoundError, eigenfrequencies, resonances
    from .response import solve
    from .solver import MODELS, BeamModel, FrequencyRangeError


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


def contact_resonance(probe: Probe, contact: Contact, model: str = "m3", mode: int = 1,
                      x_over_l: float = 0.5) -> Resonance:
    """Contact resonance f_CR (peak of the piezo-driven |z(x)|, default mid-lever), undamped f and Q.

    ``mode`` 1 is the first contact mode (the f_CR of the paper); 2 and 3 on request.
    """
    from .resonance import resonances
    from .solver import BeamModel

    return resonances(BeamModel(probe, contact, model), x_over_l, mode)[0]


__all__ = [
    "BETA1_L", "CHANNELS", "MODELS", "BeamModel", "Contact", "Drive", "FrequencyRangeError",
    "NullPoint", "NullspotError", "OperatingPoints", "ParameterError", "Probe", "Resonance",
    "ResonanceNotFoundError", "contact_resonance", "dump_probe", "eigenfrequencies", "load_probe",
    "operating_points", "operating_points_batch", "preset", "resonances", "solve",
]
