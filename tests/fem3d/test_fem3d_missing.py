"""Without the fem3d extra the package imports and every solve says how to install it.

Kept apart from test_fem3d.py, which is skipped as a whole when ngsolve is absent."""

import pytest


def test_missing_ngsolve_message(monkeypatch):
    import builtins

    from nullspot.fem3d.errors import FEMNotInstalledError, require_ngsolve

    real = builtins.__import__

    def fake(name, *a, **k):
        if name.startswith("ngsolve") or name.startswith("netgen"):
            raise ImportError("No module named 'ngsolve'", name="ngsolve")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(FEMNotInstalledError, match=r"pip install 'nullspot\[fem3d\]'"):
        require_ngsolve()
