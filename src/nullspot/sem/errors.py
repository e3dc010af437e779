"""Errors and warnings raised by :mod:`nullspot.sem`.

Every error is a :class:`nullspot.errors.NullspotError` (so the ``nullspot`` entry point prints it
as one line) and a ``ValueError`` (the input image, not the code, is at fault). Warnings are
:class:`SEMWarning` subclasses so users can filter them with :mod:`warnings`.
"""

from __future__ import annotations

from ..errors import NullspotError


class SEMError(NullspotError, ValueError):
    """An SEM image could not be measured; the message says what was wrong and what to do."""


class ScaleError(SEMError):
    """No pixel size in the image metadata and none given (or the one given is invalid)."""


class FeatureNotFoundError(SEMError):
    """A feature needed for a measurement (lever, chip edge, tip, ...) was not found."""


class LeverCutOffError(SEMError):
    """A feature needed for a measurement touches the image border, so it is not fully imaged."""


class ImplausibleGeometryError(SEMError):
    """A measured probe dimension lies outside what a real AFM probe (or the image) allows."""


class SEMWarning(UserWarning):
    """A measurement was made but is less reliable than usual, or a value came from elsewhere."""


class TipNotVisibleWarning(SEMWarning):
    """The tip apex is not visible in the top view (lever imaged from the back side)."""


def require_sem_extra(*modules: str) -> None:
    """Raise a one-line :class:`SEMError` when an image library of the ``sem`` extra is missing."""
    import importlib

    for name in modules or ("tifffile", "skimage"):
        try:
            importlib.import_module(name)
        except ImportError:
            raise SEMError(f"SEM analysis needs {name}; install the sem extra: pip install 'nullspot[sem]'") from None
