"""The public API of nullspot, as the documentation sees it: one list, used by the Sphinx build
(API pages, and the build fails on a public name without a docstring) and by
``tests/test_docstrings.py`` (the same check without Sphinx).

Public means: every name in ``__all__`` of ``nullspot`` and of each subpackage; for a subpackage
without ``__all__`` (``nullspot.studies``) every public name defined in its modules; the modules
the tutorials teach (:data:`MODULES`); and, of each public class, every public method and property
defined on it.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from typing import Any, NamedTuple

#: packages whose ``__all__`` (or, without one, whose modules' public names) are documented
PACKAGES = ("nullspot", "nullspot.experiment", "nullspot.instrument", "nullspot.studies", "nullspot.fem3d",
            "nullspot.sem", "nullspot.report", "nullspot.figures")
#: modules documented in full because the tutorials and theory pages send readers there
MODULES = ("nullspot.instrument.registry", "nullspot.instrument.asylum", "nullspot.instrument.replay",
           "nullspot.instrument.calibrate", "nullspot.contact", "nullspot.solver",
           "nullspot.nulls", "nullspot.minima", "nullspot.dho", "nullspot.resonance", "nullspot.drive",
           "nullspot.instrument.fit", "nullspot.instrument.stage", "nullspot.spot")


class PublicName(NamedTuple):
    section: str  #: the package or module page it is listed on
    name: str  #: dotted path under which it is documented (``nullspot.solve``)
    obj: Any
    kind: str  #: "class", "function" or "data"


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "class"
    if callable(obj):
        return "function"
    return "data"


def _defined_in(module) -> list[str]:
    return [n for n, o in vars(module).items() if not n.startswith("_")
            and getattr(o, "__module__", None) == module.__name__ and (inspect.isclass(o) or inspect.isfunction(o))]


def public_names() -> list[PublicName]:
    """Every documented public name, in page order (each object once, under its first page)."""
    out: list[PublicName] = []
    seen: set[int] = set()

    def add(section, module, names):
        for n in names:
            obj = getattr(module, n)
            if inspect.ismodule(obj) or (id(obj) in seen and _kind(obj) != "data"):
                continue
            seen.add(id(obj))
            out.append(PublicName(section, f"{section}.{n}", obj, _kind(obj)))

    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        if hasattr(pkg, "__all__"):
            add(pkg_name, pkg, pkg.__all__)
        else:
            for info in pkgutil.iter_modules(pkg.__path__):
                if not info.name.startswith("_"):
                    mod = importlib.import_module(f"{pkg_name}.{info.name}")
                    add(mod.__name__, mod, _defined_in(mod))
    for mod_name in MODULES:
        mod = importlib.import_module(mod_name)
        add(mod_name, mod, getattr(mod, "__all__", None) or _defined_in(mod))
    return out


def own_docstring(obj: Any) -> str:
    """The docstring written for ``obj`` itself (not inherited, not a dataclass's generated signature)."""
    doc = obj.__dict__.get("__doc__") if inspect.isclass(obj) else getattr(obj, "__doc__", None)
    if isinstance(obj, property):
        doc = obj.fget.__doc__ if obj.fget else None
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj) and doc and doc.startswith(obj.__name__ + "("):
        return ""
    return inspect.cleandoc(doc) if isinstance(doc, str) else ""


def members(cls: type) -> list[tuple[str, Any]]:
    """Public methods and properties defined on ``cls`` itself."""
    out = []
    for n, v in vars(cls).items():
        if n.startswith("_"):
            continue
        f = v.__func__ if isinstance(v, (classmethod, staticmethod)) else v
        if inspect.isfunction(f) or isinstance(v, property):
            out.append((n, f))
    return out


def missing_docstrings() -> list[str]:
    """Dotted names of public functions, classes, methods and properties without a docstring."""
    missing = []
    for p in public_names():
        if p.kind == "data":
            continue
        if not own_docstring(p.obj):
            missing.append(p.name)
        if p.kind == "class":
            missing += [f"{p.name}.{n}" for n, m in members(p.obj) if not own_docstring(m)]
    return missing
