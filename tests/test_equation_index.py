"""docs/equations.md stays true: every paper equation S1–S18 and Table 1 point maps to an existing object."""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

INDEX = Path(__file__).resolve().parents[1] / "docs" / "equations.md"
ROW = re.compile(r"^\|\s*(?P<eq>[^|]+?)\s*\|\s*`(?P<name>[\w.]+)`\s*\|\s*(?P<desc>.+?)\s*\|\s*$")


def _rows() -> list[tuple[str, str, str]]:
    rows = [(m["eq"], m["name"], m["desc"]) for line in INDEX.read_text(encoding="utf-8").splitlines()
            if (m := ROW.match(line))]
    assert rows, "no table rows found in docs/equations.md"
    return rows


def _cited(doc: str) -> set[str]:
    """Equation labels a docstring cites, ranges such as "S6–S8" expanded."""
    out = set()
    for a, b in re.findall(r"\bS(\d+)(?:\s*[–-]\s*S?(\d+))?\b", doc):
        out.update(f"S{n}" for n in range(int(a), int(b or a) + 1))
    return out


def _resolve(name: str):
    """Import the longest module prefix of ``name`` and walk the remaining attributes."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(name)


def test_every_equation_listed_once():
    eqs = [eq for eq, _, _ in _rows()]
    for n in range(1, 19):
        assert eqs.count(f"S{n}") == 1, f"S{n} must appear exactly once in the index"
    for point in ("D-NS", "S-NS", "D-ESBS", "S-ESBS"):
        assert f"Table 1: {point}" in eqs
    assert "f_CR" in eqs and "Q" in eqs


@pytest.mark.parametrize("eq,name,desc", _rows())
def test_listed_name_exists_and_cites_equation(eq, name, desc):
    assert name.startswith("nullspot."), name
    obj = _resolve(name)
    assert desc.strip(), f"{eq}: empty description"
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{name} has no docstring"
    if re.fullmatch(r"S\d+", eq):
        assert eq in _cited(doc), f"the docstring of {name} does not cite Eq. {eq}"
    elif eq.startswith("Table 1"):
        assert "Table 1" in doc, f"the docstring of {name} does not cite Table 1"


def test_checker_rejects_a_missing_name_and_an_uncited_equation():
    with pytest.raises(AttributeError):
        _resolve("nullspot.solver.NoSuchSolver")
    assert "S4" not in _cited("Eqs. S3 and S5–S6 (S14)")
