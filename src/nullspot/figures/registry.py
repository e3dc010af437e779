"""Figure names -> modules (imported lazily so `nullspot figures --only fig1` stays quick).

Each module defines ``data_NAME() -> xarray.Dataset`` and ``draw_NAME(ds) -> Figure``.
"""

from __future__ import annotations

import importlib

from ..errors import ParameterError

FIGURES: dict[str, str] = {
    "fig1": "concept",
    "fig2a": "stiffness",
    "fig2b": "stiffness",
    "fig2c": "stiffness",
    "fig5": "fem",
    "figS2": "overhang",
    "figS3": "design",
    "figS9": "stiffness",
    "figS10": "stiffness",
    "figS11": "design",
    "figS13": "overhang",
    "figS14": "overhang",
    "figS15": "overhang",
    "figS16": "overhang",
    "figS17": "design",
}
#: Figures that need an extra, and what to tell the user when it is missing.
NEEDS_EXTRA = {"fig5": "fem3d"}
#: Figures that share a computation (cached inside the process, e.g. the four-model benchmark of
#: S14b and S16): ``nullspot figures`` renders each group in one task, one after the other.
TOGETHER = (("figS14", "figS16"),)


def names() -> list[str]:
    """Names of every figure ``nullspot figures`` can build, in order."""
    return list(FIGURES)


def _check(name: str) -> None:
    if name not in FIGURES:
        raise ParameterError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}")


def _module(name: str):
    _check(name)
    return importlib.import_module(f".{FIGURES[name]}", __package__)


def import_all() -> None:
    """Import every figure module (before a pool forks, so that its workers inherit them)."""
    for module in dict.fromkeys(FIGURES.values()):
        importlib.import_module(f".{module}", __package__)


def groups(chosen: list[str]) -> list[tuple[str, ...]]:
    """``chosen`` as tasks: each :data:`TOGETHER` group (its members in ``chosen``) once, the others alone."""
    out, seen = [], set()
    for name in chosen:
        if name not in seen:
            group = next((tuple(n for n in g if n in chosen) for g in TOGETHER if name in g), (name,))
            seen.update(group)
            out.append(group)
    return out


def missing_extra(name: str) -> str | None:
    """The extra ``name`` needs and that is not installed, else None."""
    extra = NEEDS_EXTRA.get(name)
    if extra == "fem3d":
        from .fem import fem_available

        return None if fem_available() else "fem3d"
    return None


def data(name: str):
    """The Dataset behind one figure (everything its drawing needs)."""
    return getattr(_module(name), f"data_{name}")()


def draw(name: str, ds):
    """The figure drawn from its Dataset alone."""
    return getattr(_module(name), f"draw_{name}")(ds)


def build(name: str):
    """(Figure, Dataset) for one figure name."""
    ds = data(name)
    return draw(name, ds), ds
