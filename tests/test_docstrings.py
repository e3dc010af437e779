"""Every public name has its own docstring (the check the docs build makes, without Sphinx).

The list of public names lives in docs/_ext/public_api.py, the one place the API reference is
generated from."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_ext"))
import public_api  # noqa: E402

pytest.importorskip("ngsolve", reason="the fem3d extra is part of the public API")
pytest.importorskip("skimage", reason="the sem extra is part of the public API")


def test_every_public_name_has_a_docstring():
    assert public_api.missing_docstrings() == []


def test_the_public_list_covers_the_package_exports():
    import nullspot

    documented = {p.name for p in public_api.public_names()}
    assert {f"nullspot.{n}" for n in nullspot.__all__} <= documented
    assert len(documented) > 150


def test_the_check_sees_a_missing_docstring():
    from dataclasses import dataclass

    @dataclass
    class Undocumented:
        x: int = 0

        def method(self):
            return self.x

    assert public_api.own_docstring(Undocumented) == ""  # the dataclass's generated signature is no docstring
    assert [n for n, m in public_api.members(Undocumented) if not public_api.own_docstring(m)] == ["method"]
