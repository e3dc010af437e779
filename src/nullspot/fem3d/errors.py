"""Errors raised by :mod:`nullspot.fem3d`.

Every error is a :class:`nullspot.errors.NullspotError`, so the ``nullspot`` entry point prints it
as one line with a non-zero exit code. Bad input (geometry, material, contact values) raises
:class:`~nullspot.errors.ParameterError` (a ``ValueError``); failures of meshing or solving raise
:class:`FEMError` subclasses (``RuntimeError``).
"""

from __future__ import annotations

from ..errors import NullspotError, ParameterError

#: The one-line instruction given whenever NGSolve/Netgen is missing.
INSTALL_HINT = "install the fem3d extra: pip install 'nullspot[fem3d]'"


class FEMError(NullspotError, RuntimeError):
    """A 3-D finite-element model could not be built or solved."""


class FEMNotInstalledError(FEMError):
    """NGSolve (with Netgen/OpenCascade) is not installed."""


class FEMGeometryError(ParameterError):
    """The probe geometry (parameters or STL) cannot be turned into a 3-D model (bad input)."""


class FEMSolveError(FEMError):
    """Meshing, the eigenvalue solve or the resonance search failed."""


def require_ngsolve():
    """Import and return :mod:`ngsolve`, or raise :class:`FEMNotInstalledError` with the hint."""
    try:
        import ngsolve  # noqa: F401
        import netgen.occ  # noqa: F401
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise FEMNotInstalledError(f"nullspot fem3d needs NGSolve/Netgen ({exc.name or exc}); {INSTALL_HINT}") from None
    ngsolve.SetNumThreads(_threads())
    return ngsolve


def _threads() -> int:
    """NGSolve's thread count: ``NULLSPOT_THREADS`` or ``OMP_NUM_THREADS`` when set, else the CPUs available."""
    import os

    for var in ("NULLSPOT_THREADS", "OMP_NUM_THREADS"):
        try:
            n = int(os.environ.get(var, ""))
        except ValueError:
            continue
        if n >= 1:
            return n
    from ..parallel import default_workers

    return default_workers()
