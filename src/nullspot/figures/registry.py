"""Figure names -> builders (imported lazily so `nullspot figures --only fig1` stays quick)."""

from __future__ import annotations

import importlib

from ..errors import ParameterError

FIGURES: dict[str, tuple[str, str]] = {
    "fig1": ("concept", "fig1"),
    "fig2a": ("stiffness", "fig2a"),
    "fig2b": ("stiffness", "fig2b"),
    "fig2c": ("stiffness", "fig2c"),
    "figS2": ("overhang", "figS2"),
    "figS3": ("design", "figS3"),
    "figS9": ("stiffness", "figS9"),
    "figS10": ("stiffness", "figS10"),
    "figS11": ("design", "figS11"),
    "figS13": ("overhang", "figS13"),
    "figS14": ("overhang", "figS14"),
    "figS15": ("overhang", "figS15"),
    "figS16": ("overhang", "figS16"),
    "figS17": ("design", "figS17"),
}


def names() -> list[str]:
    return list(FIGURES)


def build(name: str):
    """(Figure, Dataset) for one figure name."""
    if name not in FIGURES:
        raise ParameterError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}")
    module, func = FIGURES[name]
    mod = importlib.import_module(f".{module}", __package__)
    return getattr(mod, func)()
