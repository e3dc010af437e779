"""fit-sweep through the report's adapter: a fit that fails or does not describe the data is listed
with its reasons, never shown as a result; a fit that succeeds is shown beside the answer."""

from __future__ import annotations

import pytest

from nullspot.instrument import fit as fit_module
from nullspot.probe import preset
from nullspot.report import adapter
from nullspot.report.build import _fit_row, _warnings


@pytest.fixture(scope="module")
def load500(virtual_run):
    found = adapter.analyse(virtual_run["run"] / "L500nN")
    assert found["layout"] == "sweep"
    return found


class _Fake:
    def __init__(self, d):
        self.d = d

    def to_dict(self):
        return dict(self.d)


def _fit(monkeypatch, found, behaviour):
    def fake(*a, **k):
        if isinstance(behaviour, Exception):
            raise behaviour
        return _Fake(behaviour)

    monkeypatch.setattr(fit_module, "fit_sweep", fake)
    a = found["loads"][0]
    d = adapter.fit_model(a, preset("multi75e-g"), detection="displacement", spot_um=4.0)
    d["figure"] = None
    return a, d, _warnings(a.folder, found, {a.label: d})


def test_fit_error_is_listed_with_its_reason(monkeypatch, load500):
    a, d, warns = _fit(monkeypatch, load500, fit_module.FitError("the stage origin sits on its bound"))
    assert d["ok"] is False
    failed = [w for w in warns if w["kind"] == "fit failed"]
    assert failed and "the stage origin sits on its bound" in failed[0]["message"] and failed[0]["load"] == a.label


def test_fit_that_says_not_ok_is_listed(monkeypatch, load500):
    _, d, warns = _fit(monkeypatch, load500, {"ok": False, "reasons": ["χ²ᵣ = 40 above the threshold 3"],
                                              "d_ns_um": 27.0, "d_ns_ci_um": [26.9, 27.1]})
    assert d["ok"] is False and any("χ²ᵣ = 40" in w["message"] for w in warns if w["kind"] == "fit failed")
    row = _fit_row("500 nN", d)
    assert row["ok"] is False and row["reasons"] == ["χ²ᵣ = 40 above the threshold 3"]
