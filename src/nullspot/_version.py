"""The package version (one home; read by the package and by the provenance of every result)."""

__version__ = "0.1.0"
