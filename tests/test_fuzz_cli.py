"""Fuzz every CLI command's options (issue 15, item 5): hostile values never give a traceback, a
``--json`` run that exits 0 prints valid JSON (no NaN), and every non-zero exit prints exactly one
``error:`` line.

The options are read from the click commands themselves, so a new option is fuzzed without
touching this file. Commands run in-process (:func:`nullspot.cli.main`) on small inputs (a
3-position virtual run, 3-point grids, 2 Monte Carlo samples) so the whole suite stays within
about two minutes; examples are derandomised so CI is reproducible.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import os

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from nullspot import cli_kit as kit  # noqa: E402
from nullspot.cli import app, main  # noqa: E402


def run_main(args: list[str]) -> tuple[int, str, str]:
    """``main(args)`` in-process with captured output; an escaping exception is a test failure."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def _no_nan(text: str):
    def bad(c):
        raise ValueError(f"not JSON: {c}")
    return json.loads(text, parse_constant=bad)


def check_outcome(args, code: int, out: str, err: str) -> None:
    """The contract of every command, whatever it was given."""
    assert "Traceback" not in out + err, (args, err)
    if code == 0:
        if "--json" in args:
            _no_nan(out.strip().splitlines()[-1] if out.strip() else "")
    else:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        errors = [ln for ln in lines if ln.startswith("error: ")]
        assert len(errors) == 1, (args, err)
        assert lines[-1] == errors[0], (args, err)  # nothing after the error line


def _commands():
    import typer.main

    group = typer.main.get_command(app)
    return group.commands


COMMANDS = _commands()


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A 3-position, one-load virtual run and a scratch folder, made once."""
    root = tmp_path_factory.mktemp("fuzz")
    run = root / "run"
    code, _, err = run_main(["acquire", "--out", run, "--positions", "0:3:1", "--loads", "500", "--quiet"])
    assert code == 0, err
    (root / "a_folder").mkdir()
    (root / "text.txt").write_text("not a data file")
    return {"root": root, "run": run, "sweep": run / "L500nN"}


_counter = itertools.count()


def base_args(name: str, w: dict) -> list[str]:
    """Small, valid arguments for each command (heavy ones kept tiny)."""
    r = w["root"]
    fresh = r / f"out{next(_counter)}"
    return {
        "sweep": ["--k1-range", "1e3:1e5:3", "--no-refine", "--workers", "1", "--quiet"],
        "map": ["--n-frequencies", "8"],
        "benchmark-models": ["--k1-range", "1e3:1e5:2"],
        "design": ["--vary", "tilt_deg=5:10:2", "--workers", "1", "--quiet"],
        "dc-ramp": ["--bias-range", "-1:1:3"],
        "budget": ["--samples", "2", "--workers", "1", "--quiet"],
        "figures": ["--only", "fig1", "--out", fresh, "--workers", "1", "--quiet"],
        "acquire": ["--out", fresh, "--positions", "0:2:1", "--loads", "500", "--quiet"],
        "analyze-sweep": [w["sweep"]],
        "analyze-contrast": [w["sweep"]],
        "analyze-load": [w["run"]],
        "report": [w["run"], "--out", r / f"r{next(_counter)}.html", "--no-fit", "--quiet"],
        "fit-sweep": [w["sweep"]],
        "calibrate": ["--f1-khz", "75"],
        "fem3d": ["--kstar", "1e5", "--mesh", "coarse"],
        "sem-measure": [r / "missing.tif"],
    }.get(name, [])


NUMBERS = ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "abc", "", " ", "1", "0.5", "1e-300", "75"]
INTEGERS = ["0", "-1", "1", "2", "2.5", "abc", "", "100000000", "99999999999999999999", "nan"]
TEXTS = ["", " ", "x", "nan", "1:2:3", "1e3:1e4:2", "1:2:1000000000", "-inf:1:3", "0:1:1e-12", "2:1:3", "1,2",
         "nan,1", "tilt_deg=nan", "tilt_deg=0:1:2", "1e3:1e5", "0.8:1", "piezo", "slope", "virtual", "fig1",
         "kcone", "m7", "tcp://127.0.0.1:1"]


def path_values(w: dict) -> list[str]:
    r = w["root"]
    return ["", ".", str(r / "a_folder"), str(r / "missing" / "x.nc"), str(r / "x.nc"), str(r / "x.png"),
            str(r / "text.txt"), str(r / "x.toml"), str(r / "x.html"), str(w["run"])]


def values_for(param, w: dict) -> list[str]:
    t = param.type.name
    if t == "float":
        return NUMBERS
    if t == "integer":
        return INTEGERS
    if t == "path":
        return path_values(w)
    if t == "choice":
        return [*map(str, getattr(param.type, "choices", [])), "m9", ""]
    return TEXTS


def fuzzable(cmd) -> list:
    return [p for p in cmd.params if getattr(p, "opts", None) and p.opts[0].startswith("--")
            and p.name not in ("help", "scheduler") and not getattr(p, "hidden", False)]


#: Examples per command: cheap commands many, those whose valid runs take seconds few.
EXAMPLES = {"fem3d": 3, "figures": 4, "fit-sweep": 4, "report": 4, "acquire": 6, "calibrate-cone": 5, "benchmark-models": 6,
            "analyze-contrast": 8, "analyze-load": 6, "budget": 8, "design": 8}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_fuzz_command(name, world, monkeypatch):
    monkeypatch.chdir(world["root"])
    cmd = COMMANDS[name]
    params = fuzzable(cmd)
    if not params:
        pytest.skip(f"{name} has no options to fuzz")

    @st.composite
    def arguments(draw):
        args = base_args(name, world)
        for _ in range(draw(st.integers(1, 2))):
            p = draw(st.sampled_from(params))
            opt = max(p.opts, key=len)
            if getattr(p, "is_flag", False):
                args.append(draw(st.sampled_from(list(p.opts) + list(getattr(p, "secondary_opts", [])))))
                continue
            value = draw(st.sampled_from(values_for(p, world)))
            if opt in args and not getattr(p, "multiple", False):  # replace the base value
                i = args.index(opt)
                args[i + 1] = value
            else:
                args += [opt, value]
        if any(p.name == "as_json" for p in cmd.params) and draw(st.booleans()):
            args.append("--json")
        return [name, *map(str, args)]

    # NULLSPOT_FUZZ_SCALE=10 explores ten times as many (random) examples; CI runs the fixed set
    scale = float(os.environ.get("NULLSPOT_FUZZ_SCALE", "1"))
    @settings(max_examples=max(1, int(EXAMPLES.get(name, 30) * scale)), deadline=None, derandomize=scale == 1,
              database=None,
              suppress_health_check=list(HealthCheck))
    @given(arguments())
    def run(args):
        code, out, err = run_main(args)
        check_outcome(args, code, out, err)

    run()


def test_every_integer_option_has_a_stated_bound():
    """Sizes are bounded where they are parsed (item 7): each integer option has a rule."""
    for name, cmd in COMMANDS.items():
        for p in cmd.params:
            if p.type.name == "integer" and p.opts:
                rule = kit.option_rule(name, max(p.opts, key=len), "integer")
                assert rule.kind == "int" and rule.high is not None, (name, p.opts)


@pytest.mark.parametrize("args,words", [
    (["operating-points", "--overhang-width-ratio", "nan", "--json"], "--overhang-width-ratio"),
    (["acquire", "--drift-per-hour", "nan", "--out", "x"], "--drift-per-hour"),
    (["dc-ramp", "--bias-range=-inf:1:3"], "--bias-range"),
    (["budget", "--threshold-pm", "nan"], "--threshold-pm"),
    (["analyze-load", "--slope-fraction", "2", "."], "--slope-fraction"),
    (["analyze-contrast", "--spot-um", "-1", "."], "--spot-um"),
    (["sweep", "--workers", "0"], "--workers"),
    (["operating-points", "--probe", ""], "--probe"),
    (["sweep", "--out", ""], "--out"),
    (["sweep", "--k1-range", "1:2:1000000000"], "--k1-range"),
    (["map", "--n-frequencies", "100000000"], "--n-frequencies"),
    (["budget", "--samples", "100000000"], "--samples"),
    (["analyze-sweep", "--bootstrap", "100000000", "."], "--bootstrap"),
    (["acquire", "--positions", "0:1:1e-12", "--out", "x"], "--positions"),
    (["analyze-sweep", ""], "PATHS"),
])
def test_issue_cases_name_the_option(args, words, tmp_path, monkeypatch):
    """The cases of issue 15 item 5/7: one error line naming the option as typed, nothing written."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(args)
    check_outcome(args, code, out, err)
    assert code != 0 and words in err, (args, err)
    assert not list(tmp_path.iterdir())


def test_png_folder_is_refused_not_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "DIR").mkdir()
    code, out, err = run_main(["map", "--n-frequencies", "8", "--png", "DIR"])
    check_outcome([], code, out, err)
    assert code != 0 and "--png" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["DIR"] and not list((tmp_path / "DIR").iterdir())


def test_json_never_prints_nan(monkeypatch):
    """A result holding NaN prints ``null`` (json_clean), and the document parses strictly."""
    doc = kit.json_dumps({"a": float("nan"), "b": [1.0, float("inf")], "c": complex(1, float("nan"))})
    assert _no_nan(doc) == {"a": None, "b": [1.0, None], "c": [1.0, None]}
