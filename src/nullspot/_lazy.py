"""PEP 562 lazy exports for package ``__init__`` modules (start-up time is a feature).

``__getattr__, __dir__ = lazy_exports(__name__, {"Name": "submodule", ...})`` makes
``package.Name`` import ``package.submodule`` on first access only, then caches it. A value may
also be ``("absolute.module", "attribute")`` to re-export a name under another name.

An export may share its name with a submodule (``experiment.spectrogram``, the function, lives
in ``experiment/spectrogram.py``): importing that submodule would normally bind the *module* on
the package and hide the function. The package then does not bind it (the module stays reachable
through ``sys.modules`` and its full name), as an eager ``from .spectrogram import spectrogram`` did.
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Callable, Mapping
from typing import Any, Union

Home = Union[str, tuple[str, str]]


class _LazyPackage(types.ModuleType):
    """A package whose exports named like a submodule are not replaced by that submodule."""

    _lazy_names: frozenset[str] = frozenset()

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and name in self._lazy_names:
            return
        super().__setattr__(name, value)


def lazy_exports(package: str, names: Mapping[str, Home]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` that load ``names`` on first use."""
    mod = sys.modules[package]
    homes = {k: ((f"{package}.{v}", k) if isinstance(v, str) else tuple(v)) for k, v in names.items()}
    mod.__class__ = _LazyPackage
    vars(mod)["_lazy_names"] = frozenset(homes)

    def __getattr__(name: str) -> Any:
        try:
            module, attr = homes[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module), attr)
        vars(mod)[name] = value  # later look-ups skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(mod)) | set(homes))

    return __getattr__, __dir__
