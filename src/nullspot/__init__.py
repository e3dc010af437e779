"""nullspot: quantitative PFM from the mechanics of the AFM probe.

Data flow: :class:`Probe` + :class:`Contact` + :class:`Drive` -> :class:`BeamModel` (closed-form
two-segment solver, models m1–m4) -> :func:`solve` (labelled fields) -> observables
(:func:`contact_resonance`, :func:`operating_points`).
"""

from .contact import Contact
from .drive import CHANNELS, Drive
from .errors import FrequencyRangeError, NullspotError, ParameterError, ResonanceNotFoundError
from .nulls import NullPoint, OperatingPoints, operating_points, operating_points_batch
from .probe import BETA1_L, Probe, dump_probe, load_probe, preset
from .resonance import Resonance, eigenfrequencies, resonances
from .response import solve
from .solver import MODELS, BeamModel

__version__ = "0.1.0"


def contact_resonance(probe: Probe, contact: Contact, model: str = "m3", mode: int = 1,
                      x_over_l: float = 0.5) -> Resonance:
    """Contact resonance f_CR (peak of the piezo-driven |z(x)|, default mid-lever), undamped f and Q.

    ``mode`` 1 is the first contact mode (the f_CR of the paper); 2 and 3 on request.
    """
    return resonances(BeamModel(probe, contact, model), x_over_l, mode)[0]


__all__ = [
    "BETA1_L", "CHANNELS", "MODELS", "BeamModel", "Contact", "Drive", "FrequencyRangeError",
    "NullPoint", "NullspotError", "OperatingPoints", "ParameterError", "Probe", "Resonance",
    "ResonanceNotFoundError", "contact_resonance", "dump_probe", "eigenfrequencies", "load_probe",
    "operating_points", "operating_points_batch", "preset", "resonances", "solve",
]
