"""Fuzz every CLI command's options (issue 15, item 5): hostile values never give a traceback, a
``--json`` run that exits 0 prints valid JSON (no NaN), and every non-zero exit prints exactly one
``error:`` line.

The options are read from the click commands themselves, so a new option is fuzzed without
touching this file. Commands run in-process (:func:`nullspot.cli.main`) on small inputs (a
3-position virtual run, 3-point grids, 2 Monte Carlo samples) so the whole suite stays within
about two minutes; examples are derandomised so CI is reproducible.
"""

from __future__ import annotations

import os

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from nullspot import cli_kit as kit  # noqa: E402


def _harness():
    """The battery's harness (benchmarks/hostile.py): one home for the runner, the contract check,
    the small base arguments and the hostile value pools."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "hostile.py"
    spec = importlib.util.spec_from_file_location("nullspot_hostile_battery", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


H = _harness()
run_main, check_outcome, base_args, values_for, fuzzable = H.run_main, H.check_outcome, H.base_args, H.values_for, \
    H.fuzzable
_no_nan = H.strict_json
COMMANDS = H.commands()


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A 3-position, one-load virtual run and a scratch folder, made once."""
    return H.make_world(tmp_path_factory.mktemp("fuzz"))


#: Examples per command: cheap commands many, those whose valid runs take seconds few.
EXAMPLES = {"fem3d": 3, "figures": 4, "fit-sweep": 4, "report": 4, "acquire": 6, "calibrate-cone": 5,
            "benchmark-models": 6, "analyze-contrast": 8, "analyze-load": 6, "budget": 8, "design": 8}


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
            args = H.with_option(args, opt, draw(st.sampled_from(values_for(p, world))), getattr(p, "multiple", False))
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
