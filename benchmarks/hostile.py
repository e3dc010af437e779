"""The bad-argument battery of issue 15 (item 5/7): every option of every command, given hostile
values, in-process; prints a counts table (tried / correct / failed per category).

    python benchmarks/hostile.py            # the whole battery (a few minutes on 1 core)
    python benchmarks/hostile.py --quick    # one command in three

A case is **correct** when nothing escapes as a traceback and

* the category must be refused (non-finite numbers, sizes above the stated bound, empty values,
  unusable output paths, malformed grids): the exit code is non-zero and stderr is exactly one
  ``error:`` line naming the option as the user typed it;
* otherwise (a value that may be valid, e.g. ``0`` or ``-1`` for a signed quantity): either that
  one-line refusal, or exit 0 with valid JSON (no NaN) when ``--json`` was asked for.

The harness (:func:`run_main`, :func:`check_outcome`, :func:`base_args`, the value pools) is also
what ``tests/test_fuzz_cli.py`` drives with hypothesis.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import sys
import tempfile
import time
from pathlib import Path


def run_main(args) -> tuple[int, str, str]:
    """``nullspot.cli.main(args)`` in-process, output captured. An escaping exception propagates."""
    from nullspot.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def strict_json(text: str):
    """``json.loads`` that refuses NaN / Infinity (what ``--json`` must never print)."""
    def bad(c):
        raise ValueError(f"not JSON: {c}")
    return json.loads(text, parse_constant=bad)


def check_outcome(args, code: int, out: str, err: str) -> None:
    """The contract of every command, whatever it was given (AssertionError otherwise)."""
    assert "Traceback" not in out + err, (args, err)
    if code == 0:
        if "--json" in args:
            strict_json(out.strip().splitlines()[-1] if out.strip() else "")
    else:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        errors = [ln for ln in lines if ln.startswith("error: ")]
        assert len(errors) == 1, (args, err)
        assert lines[-1] == errors[0], (args, err)  # nothing after the error line


def commands() -> dict:
    """The click commands of the ``nullspot`` app, by name."""
    import typer.main

    from nullspot.cli import app

    return dict(typer.main.get_command(app).commands)


def make_world(root: Path) -> dict:
    """A 3-position, one-load virtual run plus a folder and a text file, under ``root``."""
    run = root / "run"
    code, _, err = run_main(["acquire", "--out", run, "--positions", "0:3:1", "--loads", "500", "--quiet"])
    if code != 0:
        raise RuntimeError(err)
    (root / "a_folder").mkdir(exist_ok=True)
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
    """Hostile (and a few valid) values for one click parameter."""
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
    """The options of ``cmd`` worth fuzzing (not --help, not the network-bound --scheduler)."""
    return [p for p in cmd.params if getattr(p, "opts", None) and p.opts[0].startswith("--")
            and p.name not in ("help", "scheduler") and not getattr(p, "hidden", False)]


def with_option(args: list[str], opt: str, value: str, multiple: bool = False) -> list[str]:
    """``args`` with ``opt value`` (replacing the base value of a single-valued option)."""
    args = list(args)
    if opt in args and not multiple:
        args[args.index(opt) + 1] = value
    else:
        args += [opt, value]
    return args


# --------------------------------------------------------------------------------------------
# the battery
# --------------------------------------------------------------------------------------------

#: category -> (values by click type, must the value be refused?)
CATEGORIES = {
    "non-finite number": ({"float": ["nan", "inf", "-inf"]}, True),
    "not a number": ({"float": ["abc", "1,5"], "integer": ["abc", "2.5", "1e3"]}, True),
    "out-of-range number": ({"float": ["-1", "0", "1e308", "-1e308"], "integer": ["-1", "0"]}, False),
    "size above its bound": ({"integer": ["100000000", "99999999999999999999"]}, True),
    "empty value": ({"float": [""], "integer": [""], "text": ["", " "], "path": [""]}, True),
    "malformed grid/list": ({"text": ["-inf:1:3", "1:2:1000000000", "0:1:1e-12", "2:1:3", "nan,1", "1:x:3"]}, False),
}

SIZE_CASES = [  # item 7 of the issue, verbatim
    ["sweep", "--k1-range", "1:2:1000000000"], ["map", "--n-frequencies", "100000000"],
    ["budget", "--samples", "100000000"], ["analyze-sweep", "--bootstrap", "100000000", "."],
    ["acquire", "--positions", "0:1:1e-12", "--out", "x"], ["design", "--vary", "tilt_deg=0:10:100000"],
]


def _type(param) -> str:
    t = param.type.name
    return t if t in ("float", "integer", "path") else "text"


_BASE_ERRORS: dict[str, str] = {}


def _judge(args, code, out, err, must_refuse: bool, option: str) -> bool:
    try:
        check_outcome(args, code, out, err)
    except AssertionError:
        return False
    if code == 0:
        return not must_refuse
    if option in err:
        return True
    # a value that may be valid, refused for a reason the base arguments already have (e.g. the
    # missing SEM image of sem-measure's base arguments): not this option's fault
    return not must_refuse and err == _BASE_ERRORS.get(args[0])


def battery(w: dict, every: int = 1):
    """Yield (category, args, correct) for every case of the battery."""
    cmds = commands()
    names = sorted(cmds)[::every]
    for name in names:
        cmd = cmds[name]
        code, _, err = run_main([name, *base_args(name, w)])
        _BASE_ERRORS[name] = err if code else ""
        for p in fuzzable(cmd):
            if getattr(p, "is_flag", False):
                continue
            opt = max(p.opts, key=len)
            for cat, (pools, must_refuse) in CATEGORIES.items():
                for v in pools.get(_type(p), []):
                    args = [name, *map(str, with_option(base_args(name, w), opt, v, getattr(p, "multiple", False)))]
                    if any(q.name == "as_json" for q in cmd.params):
                        args.append("--json")
                    refuse = must_refuse or cat == "malformed grid/list"
                    yield cat, args, _run_judged(args, refuse, opt)
            if p.type.name == "path" and p.name in ("out", "png", "stl") and not (name in ("acquire", "figures")
                                                                                  or (name == "fem3d")):
                for v in (w["root"] / "a_folder", w["root"] / "missing" / "x.out", w["root"] / "x.unknown"):
                    args = [name, *map(str, with_option(base_args(name, w), opt, str(v)))]
                    yield "unusable output path", args, _run_judged(args, True, opt)
    for args in SIZE_CASES:
        yield "issue size cases", args, _run_judged(args, True, args[1])


def _run_judged(args, must_refuse: bool, option: str) -> bool:
    try:
        code, out, err = run_main(args)
    except BaseException as exc:  # a traceback: the worst outcome
        print(f"TRACEBACK {' '.join(args)}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return False
    ok = _judge(args, code, out, err, must_refuse, option)
    if not ok:
        print(f"FAILED {' '.join(args)} -> {code}: {' '.join(err.split())[:200]}", file=sys.stderr)
    return ok


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    every = 3 if "--quick" in argv else 1
    counts: dict[str, list[int]] = {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        import os

        here = os.getcwd()
        os.chdir(d)
        try:
            w = make_world(Path(d))
            for cat, _, ok in battery(w, every):
                c = counts.setdefault(cat, [0, 0])
                c[0] += 1
                c[1] += ok
        finally:
            os.chdir(here)
    print(f"{'category':26s} {'tried':>6s} {'correct':>8s} {'failed':>7s}")
    total = [0, 0]
    for cat, (n, good) in counts.items():
        print(f"{cat:26s} {n:6d} {good:8d} {n - good:7d}")
        total[0] += n
        total[1] += good
    print(f"{'total':26s} {total[0]:6d} {total[1]:8d} {total[0] - total[1]:7d}")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0 if total[0] == total[1] else 1


if __name__ == "__main__":
    sys.exit(main())
