"""The CLI kit: one range/list parser with one validation and one error style, and JSON cleaning."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from nullspot import cli_kit as kit
from nullspot.errors import ParameterError


# ---- ranges: the three forms -------------------------------------------------------------

def test_lin_form_is_linspace_with_stop_included():
    assert np.array_equal(kit.parse_range("-6:6:13", "--bias-range", "lin"), np.linspace(-6, 6, 13))


def test_log_form_is_geomspace():
    g = kit.parse_range("1e2:1e6:5", "--k1-range", "log")
    assert np.allclose(g, [1e2, 1e3, 1e4, 1e5, 1e6], rtol=1e-12)


def test_step_form_excludes_stop():
    assert kit.parse_range("0:36:3", "--positions", "step").tolist() == [0, 3, 6, 9, 12, 15, 18, 21, 24, 27, 30, 33]
    # a STOP one rounding error past the last point is still excluded (no 31st point at 3.0)
    assert len(kit.parse_range("0:3:0.1", "--positions", "step")) == 30


def test_one_point_grid_only_when_allowed():
    assert kit.parse_range("5:5:1", "--vary", "lin", min_points=1).tolist() == [5.0]
    with pytest.raises(ParameterError, match="N ≥ 2"):
        kit.parse_range("5:6:1", "--vary", "lin")


def test_bounds_on_values():
    with pytest.raises(ParameterError, match=r"--displacement-window must lie in \[0, 1\]"):
        kit.parse_span("0.5:1.5", "--displacement-window", low=0.0, high=1.0)
    assert kit.parse_span("0.8:1", "--displacement-window", low=0.0, high=1.0) == (0.8, 1.0)


@pytest.mark.parametrize("form,text,words", [
    ("log", "", "not empty"),
    ("log", "   ", "not empty"),
    ("log", "abc", "MIN:MAX:N"),
    ("log", "1:2", "MIN:MAX:N"),
    ("log", "1:2:3:4", "MIN:MAX:N"),
    ("log", "nan:1e3:5", "finite"),
    ("log", "1e2:inf:5", "finite"),
    ("lin", "-inf:1:3", "finite"),
    ("log", "0:1e2:5", "positive"),
    ("log", "-1:1e2:5", "positive"),
    ("log", "1e6:1e2:5", "inverted"),
    ("lin", "6:-6:5", "MIN < MAX"),
    ("lin", "1:1:5", "inverted"),
    ("log", "1e2:1e3:1", "N ≥ 2"),
    ("log", "1e2:1e3:0", "N ≥ 2"),
    ("log", "1e2:1e3:-4", "N ≥ 2"),
    ("log", "1e2:1e3:2.5", "integer N"),
    ("log", "1e2:1e3:nan", "integer N"),
    ("log", "1:2:1000000000", "at most 100000"),
    ("step", "0:1:1e-12", "at most 100000"),
    ("step", "0:30:0", "STEP > 0"),
    ("step", "0:30:-1", "STEP > 0"),
    ("step", "0:30:nan", "STEP > 0"),
    ("step", "30:0:1", "inverted"),
])
def test_bad_ranges_raise_one_parameter_error_naming_the_option(form, text, words):
    metavar = "MIN:MAX:N" if form != "step" else None
    with pytest.raises(ParameterError) as e:
        kit.parse_range(text, "--my-range", form, metavar=metavar, unit="N/m")
    msg = str(e.value)
    assert msg.startswith("--my-range ") and words in msg and "\n" not in msg
    assert msg.endswith(f"got {text!r}")  # what the user typed, verbatim


def test_too_many_points_is_checked_before_allocating():
    # 1e15 points would need petabytes: the bound must refuse before numpy is asked
    with pytest.raises(ParameterError, match="at most 10"):
        kit.parse_range("1:2:1000000000000000", "--n", "lin", max_points=10)


# ---- spans and lists -----------------------------------------------------------------------

@pytest.mark.parametrize("text,words", [
    ("500:100", "MIN < MAX"), ("100", "MIN:MAX"), ("nan:1", "finite"), ("0:10", "positive"), ("", "not empty"),
])
def test_bad_spans(text, words):
    with pytest.raises(ParameterError, match="--f-range-khz") as e:
        kit.parse_span(text, "--f-range-khz", unit="kHz", positive=True)
    assert words in str(e.value)


def test_lists():
    assert kit.parse_list("250, 750,1250", "--loads") == [250.0, 750.0, 1250.0]
    assert kit.parse_list("1;2,3", "--positions", separators=",;") == [1.0, 2.0, 3.0]
    assert kit.parse_list("512.5,300", "--apex-px", count=2, metavar="X,Y") == [512.5, 300.0]


@pytest.mark.parametrize("text,kw,words", [
    ("", {}, "not empty"), (",,", {}, "not empty"), ("1,x", {}, "comma-separated"), ("1,nan", {}, "finite"),
    ("1,inf", {}, "finite"), ("1,-3", {"positive": True}, "positive"), ("1,2,3", {"count": 2, "metavar": "X,Y"}, "X,Y"),
    ("1,2,3", {"max_items": 2}, "at most 2"),
])
def test_bad_lists(text, kw, words):
    with pytest.raises(ParameterError) as e:
        kit.parse_list(text, "--loads", **kw)
    assert str(e.value).startswith("--loads ") and words in str(e.value)


def test_assignment():
    assert kit.split_assignment(" tilt_deg = 0:20:3 ", "--vary") == ("tilt_deg", "0:20:3")
    for bad in ("tilt_deg", "=1", "tilt_deg=", ""):
        with pytest.raises(ParameterError, match="--vary must be FIELD=VALUE"):
            kit.split_assignment(bad, "--vary")


# ---- scalar checks -------------------------------------------------------------------------

def test_scalar_checks():
    assert kit.positive("2.5", "--spot-um") == 2.5
    assert kit.fraction(0.2, "--slope-fraction") == 0.2
    assert kit.count("3", "--workers") == 3
    for value in (0, -1, math.nan, math.inf, "abc"):
        with pytest.raises(ParameterError, match="--spot-um"):
            kit.positive(value, "--spot-um", unit="µm")
    with pytest.raises(ParameterError, match=r"--slope-fraction must lie in \[0, 1\]"):
        kit.fraction(2, "--slope-fraction")
    for value in (0, 10**9, 2.5, "x"):
        with pytest.raises(ParameterError, match="--workers"):
            kit.count(value, "--workers", high=64)


def test_output_path(tmp_path):
    assert kit.output_path(None, "--out") is None
    assert kit.output_path(tmp_path / "a.nc", "--out", suffixes=(".nc",)) == tmp_path / "a.nc"
    for bad, words in ((tmp_path, "is a folder"), (tmp_path / "missing" / "a.nc", "does not exist"),
                       (Path(""), "file name"), (tmp_path / "a.txt", "must end in .nc")):
        with pytest.raises(ParameterError, match="--out") as e:
            kit.output_path(bad, "--out", suffixes=(".nc",))
        assert words in str(e.value)


def test_probe_selection(tmp_path):
    import nullspot as ns

    assert kit.select_probe(None, None).name == "multi75e-g"
    f = tmp_path / "p.toml"
    f.write_text(ns.dump_probe(ns.preset("multi75e-g").replace(name="mine")))
    assert kit.select_probe(None, f).name == "mine"
    with pytest.raises(ParameterError, match="not both"):
        kit.select_probe("multi75e-g", f)


# ---- JSON -----------------------------------------------------------------------------------

def test_json_cleaning_gives_valid_json():
    obj = {"nan": math.nan, "inf": -math.inf, "np": np.float64("nan"), "f32": np.float32(1.5), "i": np.int64(3),
           "b": np.bool_(True), "arr": np.array([1.0, np.nan, np.inf]), "c": 1 + 2j, "nc": np.complex128(3 - 4j),
           "t": (1, math.nan), "p": Path("a/b.nc"), "nested": [{"x": math.nan}], 2: "int key", "s": "text", "none": None}
    text = kit.json_dumps(obj)
    back = json.loads(text)  # strict JSON: no NaN/Infinity tokens
    assert "NaN" not in text and "Infinity" not in text
    assert back["nan"] is None and back["inf"] is None and back["np"] is None
    assert back["f32"] == 1.5 and back["i"] == 3 and back["b"] is True
    assert back["arr"] == [1.0, None, None]
    assert back["c"] == [1.0, 2.0] and back["nc"] == [3.0, -4.0]
    assert back["t"] == [1, None] and back["p"] == str(Path("a/b.nc")) and back["nested"] == [{"x": None}]
    assert back["2"] == "int key" and back["s"] == "text" and back["none"] is None


def test_json_dumps_matches_json_for_clean_documents():
    d = {"model": "m3", "f_cr_hz": 366823.54, "d_ns": {"x_over_l": 0.95, "kind": "interior"}, "list": [1, 2.5]}
    assert kit.json_dumps(d) == json.dumps(d)
    assert kit.json_dumps(d, indent=2, ensure_ascii=False) == json.dumps(d, indent=2, ensure_ascii=False)


def test_json_refuses_unknown_objects():
    with pytest.raises(TypeError, match="not JSON serializable"):
        kit.json_dumps({"x": object()})


def test_fmt():
    assert kit.fmt(None) == "—" and kit.fmt(1.234) == "1.23" and kit.fmt(3.0, "8.4f") == "  3.0000"
