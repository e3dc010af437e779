"""Keep xarray from importing dask.array on its first Dataset, when nothing has used dask arrays.

xarray asks, for every variable it builds, whether the data are dask arrays; its first answer
imports ``dask.array`` (``xarray.namedarray.pycompat.DuckArrayModule("dask")``) whenever dask is
installed — and nullspot installs dask for its cluster scheduler. Measured here: the first
``xr.Dataset`` of a process took 0.50 s CPU, 0.10 s without that import, which every command that
writes a result and the first :func:`nullspot.solve` of a session paid.

The answer does not need the import: no object is a ``dask.array.Array`` unless ``dask.array`` has
been imported. So xarray's cached entry for dask is replaced by one that answers "no dask array
type" until ``dask.array`` is in ``sys.modules``, and otherwise (and for everything else it is
asked: the module, its version, whether it is available) defers to xarray's own entry, built on
first use. Nothing changes for a program that uses dask arrays. If xarray's internals are not
the ones this expects, nothing is patched.
"""

from __future__ import annotations

import sys

_TARGET = "xarray.namedarray.pycompat"


def _patch(pycompat) -> None:
    base = getattr(pycompat, "DuckArrayModule", None)
    cache = getattr(pycompat, "_cached_duck_array_modules", None)
    if not isinstance(cache, dict) or not isinstance(base, type) or "dask" in cache:
        return

    class _LazyDask(base):
        """xarray's ``DuckArrayModule("dask")``, built when first needed (see the module docstring)."""

        def __init__(self) -> None:  # noqa: D107 - the real entry is built lazily
            self._real = None

        def _entry(self):
            if self._real is None:
                self._real = base("dask")
            return self._real

        @property
        def type(self):  # noqa: A003 - xarray's attribute name
            if self._real is None and "dask.array" not in sys.modules:
                return ()
            return self._entry().type

        module = property(lambda self: self._entry().module)
        version = property(lambda self: self._entry().version)
        available = property(lambda self: self._entry().available)

    cache["dask"] = _LazyDask()


class _AfterImport:
    """A meta-path finder that patches :data:`_TARGET` right after it is executed, once."""

    def find_spec(self, name, path=None, target=None):
        if name != _TARGET:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        else:
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        loader = spec.loader
        run = getattr(loader, "exec_module", None)
        if run is None:
            return spec

        def exec_module(module):
            run(module)
            _patch(module)

        loader.exec_module = exec_module
        return spec


def install() -> None:
    """Patch xarray now if it is loaded, else when it is (called once, by ``import nullspot``)."""
    if _TARGET in sys.modules:
        _patch(sys.modules[_TARGET])
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport())
