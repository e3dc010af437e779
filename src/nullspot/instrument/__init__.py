"""Hardware-agnostic acquisition: an instrument protocol, a virtual instrument built on the solver,
and the automated load × laser-position workflow of the paper (Fig. 3a)."""

from __future__ import annotations

from .._lazy import lazy_exports

#: public name -> submodule that defines it (loaded on first use: importing the package is cheap)
_LAZY = {
    "ImageData": "protocol", "Instrument": "protocol", "InstrumentError": "protocol", "TuneData": "protocol",
    "VirtualConfig": "virtual", "VirtualInstrument": "virtual",
    "acquire": "workflow",
}

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)

__all__ = ["ImageData", "Instrument", "InstrumentError", "TuneData", "VirtualConfig", "VirtualInstrument", "acquire"]
