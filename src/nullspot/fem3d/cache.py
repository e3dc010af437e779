"""On-disk cache of 3-D results (tens of seconds each): xarray Datasets keyed by everything they depend on.

The key is the caller's description of the inputs (probe in lab units, contacts, mesh level, swept
values, ...) plus a digest of the package version, of every source file of :mod:`nullspot.fem3d`
and of the caller's functions that run the 3-D model, so that an edit of the model, of the probe or
of the caller recomputes the result. Files live in ``$NULLSPOT_CACHE/fem3d`` (default
``$XDG_CACHE_HOME/nullspot/fem3d`` or ``~/.cache/nullspot/fem3d``) or a folder the caller names;
concurrent processes wait for each other on a lock file instead of computing the same result twice.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path


def cache_dir() -> Path:
    """The default cache folder of 3-D results."""
    root = os.environ.get("NULLSPOT_CACHE") or os.path.join(os.environ.get("XDG_CACHE_HOME") or
                                                             os.path.expanduser("~/.cache"), "nullspot")
    return Path(root) / "fem3d"


def source_digest(functions: Sequence[Callable] = ()) -> str:
    """Hash of the package version, the 3-D model's source files and the source of ``functions``."""
    import inspect

    from .. import __version__

    h = hashlib.sha256(__version__.encode())
    for path in sorted(Path(__file__).parent.glob("*.py")):
        h.update(path.read_bytes())
    for func in functions:
        h.update(inspect.getsource(func).encode())
    return h.hexdigest()


def cached(key: dict, compute: Callable[[], object], *, functions: Sequence[Callable] = (),
           folder: str | os.PathLike | None = None):
    """``compute()`` (an xarray Dataset), or its cached copy for the same ``key`` and sources.

    ``key["what"]`` names the file; every other entry must be JSON-serialisable (or have a ``str``
    that identifies it). Without a writable cache folder the result is computed every time.
    """
    import xarray as xr

    from ..atomic import OutputError, file_lock
    from ..store import write_netcdf

    digest = hashlib.sha256(json.dumps({**key, "source": source_digest(functions)}, sort_keys=True,
                                       default=str).encode())
    folder = cache_dir() if folder is None else Path(folder)
    path = folder / f"{key['what']}-{digest.hexdigest()[:16]}.nc"
    with contextlib.ExitStack() as held:
        try:  # a process computing the same entry holds it: wait for it, then read its result
            held.enter_context(file_lock(folder / f".{path.stem}.lock", what=f"the cache entry {path}", wait=True))
        except OutputError:  # no writable cache: compute every time
            return compute()
        if not path.exists():
            write_netcdf(compute(), path)
        with xr.open_dataset(path) as ds:
            return ds.load()
