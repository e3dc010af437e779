"""The `nullspot` command line: JSON contract, readable table, one-line errors."""

import json
import subprocess
import sys

import pytest

import nullspot as ns
from nullspot.cli import main

KEYS = {"model", "f_cr_hz", "f_undamped_hz", "q_factor", "contact_x_over_l", "rebound",
        "d_ns", "s_ns", "d_esbs", "s_esbs"}
POINT_KEYS = {"x_over_l", "from_end_um", "depth", "kind"}


def run(capsys, *args):
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_contract(capsys):
    code, out, _ = run(capsys, "operating-points", "--model", "m4", "--k1", "1e4", "--k2-ratio", "1", "--json")
    assert code == 0
    d = json.loads(out)
    assert KEYS <= set(d)
    for key in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
        assert POINT_KEYS <= set(d[key])
    assert d["model"] == "m4"
    # the CLI is a thin shell over the Python API: same numbers
    ref = ns.operating_points(ns.preset("multi75e-g"), ns.Contact.isotropic(1e4, tip_model="cone-full"), "m4")
    assert d["f_cr_hz"] == pytest.approx(ref.resonance.frequency, rel=1e-12)
    assert d["d_ns"]["from_end_um"] == pytest.approx(ref.d_ns.from_end_um, rel=1e-12)


def test_none_kind_gives_nulls_in_json(capsys):
    # a boundary minimum still has a position; fields are null only for kind "none"
    code, out, _ = run(capsys, "operating-points", "--k1", "100", "--json")
    d = json.loads(out)
    for key in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
        p = d[key]
        if p["kind"] == "none":
            assert p["x_over_l"] is None and p["depth"] is None
        else:
            assert isinstance(p["x_over_l"], float)


def test_table_defaults(capsys):
    code, out, _ = run(capsys, "operating-points")
    assert code == 0
    for word in ("multi75e-g", "f_CR", "D-NS", "S-NS", "D-ESBS", "S-ESBS", "interior"):
        assert word in out


def test_probe_file(tmp_path, capsys):
    p = ns.preset("multi75e-g").replace(tip_setback=15e-6, name="mine")
    f = tmp_path / "probe.toml"
    f.write_text(ns.dump_probe(p))
    assert ns.load_probe(f) == p
    code, out, _ = run(capsys, "operating-points", "--probe-file", str(f), "--json")
    assert code == 0
    assert json.loads(out)["contact_x_over_l"] == pytest.approx(1 - 15 / 225)


@pytest.mark.parametrize("args,words", [
    (["--k1", "-5"], "k1"), (["--model", "m7"], "--model"), (["--k1", "abc"], "--k1"),
    (["--k2", "1", "--k2-ratio", "1"], "not both"), (["--probe", "nope"], "preset"),
    (["--probe-file", "/does/not/exist.toml"], "cannot read"), (["--quasistatic-hz", "0"], "quasistatic"),
    (["--displacement-window", "0.9"], "START:END"), (["--kcone", "0"], "--kcone"),
])
def test_bad_input_one_line(capsys, args, words):
    code, out, err = run(capsys, "operating-points", *args)
    assert code != 0
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1 and words in lines[0] and lines[0].startswith("error:")


def test_malformed_probe_file(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[probe]\nlength_um = 225\nwidth = 3\n")
    code, _, err = run(capsys, "operating-points", "--probe-file", str(f))
    assert code != 0 and "unknown probe field" in err and len(err.strip().splitlines()) == 1
    f.write_text("length_um = = 3")
    code, _, err = run(capsys, "operating-points", "--probe-file", str(f))
    assert code != 0 and "not valid TOML" in err


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "nullspot.cli", "operating-points", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert KEYS <= set(json.loads(r.stdout))


# ---- start-up (issue #13): heavy modules load only inside the commands that need them ----------

HEAVY = ("xarray", "pandas", "scipy.stats", "matplotlib", "nullspot.experiment.io", "nullspot.instrument.virtual",
         "nullspot.response", "nullspot.studies")


def _loaded_after(code: str) -> set[str]:
    script = code + "\nimport sys, json\nprint(json.dumps(sorted(sys.modules)))"
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stdout.strip().splitlines()[-1]))


def test_import_cli_and_help_load_no_heavy_module():
    loaded = _loaded_after("import nullspot.cli\nfrom nullspot.cli import main\n"
                           "import contextlib, io\nwith contextlib.redirect_stdout(io.StringIO()): main(['--help'])")
    assert not [m for m in HEAVY if m in loaded]
    assert "numpy" not in loaded  # --help shows defaults from nullspot.defaults, not from the solver
    # every sub-CLI registered itself
    assert {"nullspot.experiment.cli", "nullspot.instrument.cli", "nullspot.sem.cli", "nullspot.fem3d.cli"} <= loaded


def test_operating_points_loads_only_the_core():
    loaded = _loaded_after("from nullspot.cli import main\nimport contextlib, io\n"
                           "with contextlib.redirect_stdout(io.StringIO()): assert main(['operating-points', '--json']) == 0")
    assert not [m for m in HEAVY if m in loaded]
    # typer >= 0.29 validates every option through pydantic (+0.25 s CPU per command); pyproject pins < 0.29
    assert "pydantic" not in loaded, "stale environment: reinstall (pip install -e .) to get typer < 0.29"


def test_import_nullspot_is_lazy_but_complete():
    loaded = _loaded_after("import nullspot as ns\nassert callable(ns.preset) and callable(ns.operating_points)")
    assert "xarray" not in loaded and "nullspot.response" not in loaded
    for name in ns.__all__:
        assert getattr(ns, name) is not None
    assert set(ns.__all__) <= set(dir(ns))
    with pytest.raises(AttributeError):
        ns.no_such_name  # noqa: B018


def test_sub_cli_does_not_import_the_main_cli():
    # no upward import: a sub-CLI works on its own app without nullspot.cli
    for mod in ("nullspot.experiment.cli", "nullspot.instrument.cli", "nullspot.sem.cli", "nullspot.fem3d.cli"):
        loaded = _loaded_after(f"import typer, {mod} as m\nm.register(typer.Typer())")
        assert "nullspot.cli" not in loaded, mod
        assert not [m for m in HEAVY if m in loaded], mod


def test_one_command_app_is_made_like_the_app(capsys):
    """``main`` runs one named command through an app holding that command alone; both apps come
    from the kit's one maker, so the command parses, checks and helps the same through either."""
    from nullspot import cli, cli_kit as kit

    one = cli._app_for(["report", "--help"])
    assert one is not cli.app and [c.name for c in one.registered_commands] == ["report"]
    assert cli._app_for(["no-such-command"]) is cli.app and cli._app_for([]) is cli.app
    for attr in ("_add_completion", "pretty_exceptions_enable", "rich_markup_mode"):
        assert getattr(one, attr) == getattr(cli.app, attr) == getattr(kit.new_app(), attr)
    assert one.info.cls is cli.app.info.cls is kit.CheckedGroup
    assert one.info.no_args_is_help is cli.app.info.no_args_is_help is False
    assert one.info.help == cli.app.info.help
    assert cli.main(["report", "--help"]) == 0
    through_one = capsys.readouterr().out
    cli.app(args=["report", "--help"], standalone_mode=False, prog_name="nullspot")
    assert capsys.readouterr().out == through_one and "--spot-um" in through_one
