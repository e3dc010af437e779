"""Without the sem extra, sem-measure fails with one line naming the extra."""

import builtins

import pytest

from nullspot.sem.errors import SEMError, require_sem_extra


def test_missing_library_message(monkeypatch):
    real = builtins.__import__

    def fake(name, *a, **k):
        if name.startswith("tifffile"):
            raise ImportError("No module named 'tifffile'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    import sys

    monkeypatch.delitem(sys.modules, "tifffile", raising=False)
    with pytest.raises(SEMError, match=r"pip install 'nullspot\[sem\]'"):
        require_sem_extra("tifffile")
