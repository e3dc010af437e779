"""Pluggable instruments: the entry-point group ``nullspot.instruments``.

Drivers are found the way xarray finds its backends: every entry point of the group names an
:class:`InstrumentEntrypoint` (a subclass or an instance) and is imported only when an instrument
is listed or opened (``importlib.metadata``, cached). nullspot's own three are registered in its
``pyproject.toml``; a lab's driver package adds its own without touching nullspot::

    [project.entry-points."nullspot.instruments"]
    mylab = "mylab_afm.nullspot_driver:MyLabEntrypoint"

after which ``nullspot acquire --instrument mylab[:TARGET]`` runs the workflow on it and ``nullspot
instruments`` lists it. ``TARGET`` (everything after the first colon) is handed to
:meth:`InstrumentEntrypoint.open` untouched: a recorded folder for ``replay:DIR``, a settings file
for ``asylum:SETTINGS.toml``, whatever a lab's driver wants.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from ..errors import ParameterError
from .protocol import Instrument, InstrumentError

GROUP = "nullspot.instruments"
PROTOCOL_CALLS = ("set_load", "move_laser", "acquire_tune", "acquire_image")

# What nullspot's own pyproject registers (a test keeps the two equal); used when the package runs
# from a source tree without installed metadata.
BUILTIN = {
    "virtual": "nullspot.instrument.registry:VirtualEntrypoint",
    "replay": "nullspot.instrument.replay:ReplayEntrypoint",
    "asylum": "nullspot.instrument.asylum:AsylumEntrypoint",
}


class InstrumentEntrypoint:
    """What a driver package registers: a description, whether it is usable here, and a factory."""

    description: str = ""
    usage: str = ""  # how to name it on the command line, e.g. "replay:DIR"

    def available(self) -> tuple[bool, str]:
        """(usable on this machine, why not) — cheap: no hardware is contacted."""
        return True, ""

    def open(self, target: str | None = None, **options: Any) -> Instrument:
        """An instrument ready for the workflow; ``target`` is the text after ``NAME:``."""
        raise NotImplementedError


class VirtualEntrypoint(InstrumentEntrypoint):
    """The virtual PFM instrument on the beam solver (``options``: ``config`` = VirtualConfig)."""

    description = "virtual PFM instrument on the beam solver (Hertz load, PPLN, noise, drift, truth.json)"
    usage = "virtual | virtual:real (preset calibrated to real sweep files)"

    def open(self, target: str | None = None, *, config=None, **options: Any) -> Instrument:
        """A :class:`~nullspot.instrument.VirtualInstrument` (``config`` optional); takes no target."""
        from .virtual import VirtualInstrument

        if target == "real":  # the preset calibrated to the real sweep files
            from .virtual import realistic_config

            return VirtualInstrument(config if config is not None else realistic_config())
        if target:
            raise ParameterError(f"--instrument virtual takes no target or 'virtual:real', got 'virtual:{target}'")
        return VirtualInstrument(config)


@dataclass(frozen=True)
class InstrumentInfo:
    """One registered instrument as ``nullspot instruments`` lists it."""

    name: str
    entry_point: str  # "module:attribute"
    distribution: str
    usable: bool
    reason: str
    description: str
    usage: str

    def to_dict(self) -> dict[str, Any]:
        """The ``nullspot instruments --json`` entry of this driver."""
        return dict(self.__dict__)


@functools.lru_cache(maxsize=None)
def _entry_points() -> dict[str, tuple[EntryPoint, str]]:
    found: dict[str, tuple[EntryPoint, str]] = {}
    for ep in entry_points(group=GROUP):
        dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
        if ep.name in found and found[ep.name][0].value != ep.value:
            warnings.warn(f"two packages register the instrument {ep.name!r} ({found[ep.name][0].value} from "
                          f"{found[ep.name][1]}, {ep.value} from {dist}); using the first", stacklevel=2)
            continue
        found.setdefault(ep.name, (ep, dist))
    for name, value in BUILTIN.items():
        found.setdefault(name, (EntryPoint(name, value, GROUP), "nullspot"))
    return found


def parse_spec(spec: str) -> tuple[str, str | None]:
    """``"replay:C:\\runs\\a"`` → ``("replay", "C:\\runs\\a")``; ``"virtual"`` → ``("virtual", None)``."""
    name, sep, target = spec.partition(":")
    name = name.strip()
    if not name:
        raise ParameterError(f"--instrument must be NAME or NAME:TARGET, got {spec!r}")
    return name, (target if sep else None)


def load_entrypoint(name: str) -> InstrumentEntrypoint:
    """Import the entry point registered as ``name`` (cached by importlib)."""
    eps = _entry_points()
    if name not in eps:
        raise ParameterError(f"--instrument: unknown instrument {name!r}: registered are {', '.join(sorted(eps))} "
                             "(see `nullspot instruments`)")
    ep, dist = eps[name]
    try:
        obj = ep.load()
    except Exception as exc:  # a broken third-party package must not take the CLI down with a traceback
        raise InstrumentError(f"instrument {name!r} ({ep.value}, from {dist}) failed to import: "
                              f"{type(exc).__name__}: {exc}") from exc
    entry = obj() if isinstance(obj, type) else obj
    if not callable(getattr(entry, "open", None)):
        raise InstrumentError(f"instrument {name!r} ({ep.value}) is not an InstrumentEntrypoint (it has no open())")
    return entry


def missing_calls(inst: object) -> list[str]:
    """The protocol calls ``inst`` lacks (empty for a complete driver)."""
    return [c for c in PROTOCOL_CALLS if not callable(getattr(inst, c, None))]


def open_instrument(spec: str, **options: Any) -> Instrument:
    """Open ``NAME[:TARGET]``: refuse unusable drivers with their reason, check the protocol."""
    name, target = parse_spec(spec)
    entry = load_entrypoint(name)
    ok, why = entry.available()
    if not ok:
        raise InstrumentError(f"instrument {name!r} is not usable here: {why}")
    inst = entry.open(target, **options)
    gaps = missing_calls(inst)
    if gaps:
        raise InstrumentError(f"instrument {name!r} returned {type(inst).__name__}, which lacks "
                              f"{', '.join(gaps)} of the Instrument protocol")
    return inst


def list_instruments() -> list[InstrumentInfo]:
    """Every registered instrument with whether it is usable here (and why not)."""
    out = []
    for name, (ep, dist) in sorted(_entry_points().items()):
        try:
            entry = load_entrypoint(name)
            ok, why = entry.available()
            desc, usage = getattr(entry, "description", "") or "", getattr(entry, "usage", "") or name
        except Exception as exc:  # listed as unusable, with the reason
            ok, why, desc, usage = False, str(exc), "", name
        out.append(InstrumentInfo(name, ep.value, dist, bool(ok), why, desc, usage))
    return out
