"""The paper's model figures. Each builder returns (matplotlib Figure, xarray Dataset)."""

from .registry import FIGURES, build, names

__all__ = ["FIGURES", "build", "names"]
