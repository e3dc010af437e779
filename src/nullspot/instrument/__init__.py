"""Hardware-agnostic acquisition: an instrument protocol, a virtual instrument built on the solver,
and the automated load × laser-position workflow of the paper (Fig. 3a)."""

from .protocol import ImageData, Instrument, InstrumentError, TuneData
from .virtual import VirtualConfig, VirtualInstrument
from .workflow import acquire

__all__ = ["ImageData", "Instrument", "InstrumentError", "TuneData", "VirtualConfig", "VirtualInstrument", "acquire"]
