"""The CLI kit: what every ``nullspot`` command needs, in one light module.

Importing this module costs typer and nothing else heavy (numpy is imported inside the grid
parsers, the probe module inside :func:`select_probe`), so a sub-CLI that imports only the kit
at module level keeps ``nullspot --help`` fast. Heavy modules (xarray, pandas, scipy.stats,
matplotlib, the experiment/instrument packages) are imported *inside* the command function.

What is here
------------
* Shared options as ``Annotated`` types, each with its own default per command:
  :data:`ProbeOpt`, :data:`ProbeFileOpt`, :data:`ModelOpt`, :data:`ConeModelOpt`, :data:`OutOpt`
  (netCDF), :data:`PngOpt`, :data:`JsonOpt`, :data:`QuietOpt`, :data:`WorkersOpt`,
  :data:`SchedulerOpt`.
* One parser for lab text, with one validation and one error style. Every error is a
  :class:`~nullspot.errors.ParameterError` whose message starts with the option as the user typed
  it and ends with ``got '<what was typed>'``, so ``nullspot`` prints one ``error:`` line:

  - :func:`parse_range` — a grid: ``"lin"`` START:STOP:N (``numpy.linspace``, STOP included),
    ``"log"`` MIN:MAX:N (``numpy.geomspace``, bounds positive), ``"step"`` START:STOP:STEP
    (``numpy.arange``, STOP excluded);
  - :func:`parse_span` — MIN:MAX (two numbers, MIN < MAX);
  - :func:`parse_list` — comma-separated numbers (optionally exactly ``count`` of them);
  - :func:`split_assignment` — FIELD=VALUE (e.g. ``--vary tilt_deg=0:20:21``).

  Every number is checked finite; ``positive``, ``low``/``high`` bounds and an upper bound on
  the number of points (:data:`MAX_POINTS`, checked before anything is allocated) are options of
  the same helpers. Scalar options already converted by typer go through :func:`check_number`
  or the short forms :func:`positive`, :func:`fraction`, :func:`count`; output paths through
  :func:`output_path`.
* Every option checked where it is parsed: :data:`OPTION_RULES` states the rule of each option
  (finite, bounds with units, integer sizes with their upper bounds :data:`MAX_SWEEP_POINTS` …,
  choices, output file suffixes) and :class:`CheckedGroup` — the click group of the app — applies
  it to every value the user typed before the command body runs (:func:`check_parameters`), and
  refuses an empty value (:func:`reject_empty`). A new option gets "finite" (floats) or
  "not empty" (text, paths) for free; give it a rule here when it has a range. Writing files is
  :mod:`nullspot.atomic` (one atomic writer, folder locks).
* :func:`select_probe` (``--probe`` / ``--probe-file``), :func:`default_k2_ratio`.
* Output: :func:`fmt` (``—`` for a missing value), :func:`echo_points` (the table of the four
  operating points), :func:`json_clean` / :func:`json_dumps` / :func:`echo_json` (always valid
  JSON: NaN and ±inf → ``null``, numpy scalars and arrays → Python numbers and lists, complex →
  ``[re, im]``).

How to add a command to an existing sub-CLI
-------------------------------------------
Inside that module's ``register(app)``::

    from .. import cli_kit as kit

    def register(app: typer.Typer) -> None:
        @app.command("my-command")
        def my_command_cmd(
            probe: kit.ProbeOpt = None,
            probe_file: kit.ProbeFileOpt = None,
            k1_range: str = typer.Option("1e2:1e6:60", "--k1-range", help="MIN:MAX:N log grid, N/m."),
            spot_um: float = typer.Option(4.0, "--spot-um", help="Laser spot 1/e² diameter, µm."),
            out: kit.OutOpt = None,
            as_json: kit.JsonOpt = False,
        ) -> None:
            \"\"\"One line that ``nullspot --help`` shows.\"\"\"
            from .heavy_module import compute          # heavy imports inside the command

            pr = kit.select_probe(probe, probe_file)
            grid = kit.parse_range(k1_range, "--k1-range", "log", unit="N/m")
            kit.positive(spot_um, "--spot-um", unit="µm")
            d = compute(pr, grid, spot_um)
            if as_json:
                kit.echo_json(d)
                return
            typer.echo(f"D-NS {kit.fmt(d['d_ns_um'])} µm")

Raise :class:`~nullspot.errors.ParameterError` (or another ``NullspotError``) for bad input; the
entry point :func:`nullspot.cli.main` turns it into one ``error:`` line and exit code 2.

How to register a new sub-CLI module
------------------------------------
Write ``nullspot/<package>/cli.py`` exposing ``register(app: typer.Typer) -> None`` that adds its
commands (module level: typer and this kit only) and append ``"nullspot.<package>.cli"`` to
:data:`nullspot.cli.SUBCOMMAND_MODULES`. The sub-CLI never imports :mod:`nullspot.cli`.
"""

from __future__ import annotations

import json
import math
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer
from typer.core import TyperGroup

from .defaults import DETECTIONS
from .errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from .probe import Probe

#: Built-in probe used when neither --probe nor --probe-file is given (Table S1).
DEFAULT_PROBE = "multi75e-g"

#: Default upper bound on the points one option may ask for (grids, lists), checked before allocating.
MAX_POINTS = 100_000


class ModelName(str, Enum):
    m1 = "m1"
    m2 = "m2"
    m3 = "m3"
    m4 = "m4"


class ConeModel(str, Enum):
    scalar = "scalar"
    full = "full"


ProbeOpt = Annotated[Optional[str], typer.Option("--probe", help="Built-in probe (default multi75e-g).")]
ProbeFileOpt = Annotated[Optional[Path], typer.Option("--probe-file", help="Probe TOML file (lab units).")]
ModelOpt = Annotated[ModelName, typer.Option("--model", help="Beam model m1|m2|m3|m4.")]
ConeModelOpt = Annotated[Optional[ConeModel], typer.Option(
    "--cone-model", help="Tip cone: scalar (Eq. S18) or full (Eqs. S14–S17).")]
OutOpt = Annotated[Optional[Path], typer.Option("--out", help="Write the result to this netCDF file.")]
PngOpt = Annotated[Optional[Path], typer.Option("--png", help="Write a PNG figure of the result.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]
QuietOpt = Annotated[bool, typer.Option("--quiet", help="No progress bar.")]
WorkersOpt = Annotated[Optional[int], typer.Option("--workers", help="Local pool size (default: all CPUs).")]
SchedulerOpt = Annotated[Optional[str], typer.Option(
    "--scheduler", help="dask scheduler address, e.g. tcp://host:8786. The cluster is trusted code: its "
                        "workers run whatever the scheduler sends and the results are unpickled here, so "
                        "use only a cluster you control.")]


# --------------------------------------------------------------------------------------------
# validation: one helper, one error style ("OPTION <problem>, got '<typed>'")
# --------------------------------------------------------------------------------------------

def _fail(option: str, problem: str, typed: Any) -> ParameterError:
    shown = (typed if isinstance(typed, str) else str(typed) if isinstance(typed, int)
             else format(typed, "g") if isinstance(typed, float) else str(typed))
    return ParameterError(f"{option} {problem}, got {shown!r}")


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def _interval(low: Optional[float], high: Optional[float], low_inclusive: bool, high_inclusive: bool) -> str:
    lb = "[" if low is not None and low_inclusive else "("
    rb = "]" if high is not None and high_inclusive else ")"
    lo = "-inf" if low is None else format(low, "g")
    hi = "inf" if high is None else format(high, "g")
    return f"{lb}{lo}, {hi}{rb}"


def _check(value: float, option: str, typed: Any, *, unit: str = "", positive: bool = False,
           low: Optional[float] = None, high: Optional[float] = None, low_inclusive: bool = True,
           high_inclusive: bool = True) -> float:
    """The one validation of a number parsed from an option (finite, positive, inside bounds)."""
    if not math.isfinite(value):
        raise _fail(option, f"must be finite{_unit(unit)}", typed)
    if positive and not value > 0:
        raise _fail(option, f"must be positive{_unit(unit)}", typed)
    lo_ok = low is None or (value >= low if low_inclusive else value > low)
    hi_ok = high is None or (value <= high if high_inclusive else value < high)
    if not (lo_ok and hi_ok):
        raise _fail(option, f"must lie in {_interval(low, high, low_inclusive, high_inclusive)}"
                            f"{' ' + unit if unit else ''}", typed)
    return value


def check_number(value: Any, option: str, *, unit: str = "", positive: bool = False,
                 low: Optional[float] = None, high: Optional[float] = None, low_inclusive: bool = True,
                 high_inclusive: bool = True) -> float:
    """``float(value)`` checked finite (and positive / inside [low, high] when asked); else one
    :class:`ParameterError` naming ``option``. Accepts the text the user typed or typer's float."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _fail(option, f"must be a number{_unit(unit)}", value) from None
    return _check(v, option, value, unit=unit, positive=positive, low=low, high=high,
                  low_inclusive=low_inclusive, high_inclusive=high_inclusive)


def positive(value: Any, option: str, *, unit: str = "") -> float:
    """A finite number > 0 (stiffness, spot diameter, threshold, …)."""
    return check_number(value, option, unit=unit, positive=True)


def fraction(value: Any, option: str, low: float = 0.0, high: float = 1.0, *, low_inclusive: bool = True,
             high_inclusive: bool = True) -> float:
    """A finite number in [low, high] (default [0, 1])."""
    return check_number(value, option, low=low, high=high, low_inclusive=low_inclusive, high_inclusive=high_inclusive)


def count(value: Any, option: str, low: int = 1, high: int = MAX_POINTS) -> int:
    """An integer in [low, high] (samples, resamples, workers, points)."""
    try:
        n = int(value)
        if isinstance(value, float) or n != float(value):
            raise ValueError
    except (TypeError, ValueError, OverflowError):
        raise _fail(option, "must be an integer", value) from None
    if not low <= n <= high:
        raise _fail(option, f"must be an integer in [{low}, {high}]", value)
    return n


def output_path(path: Optional[Path], option: str, *, suffixes: tuple[str, ...] = ()) -> Optional[Path]:
    """A file the command may write: not empty, not a folder, in an existing folder, and with one
    of ``suffixes`` (e.g. ``(".nc",)``) when given. ``None`` passes through (option not given)."""
    if path is None:
        return None
    p = Path(path)
    if str(path).strip() in ("", "."):
        raise _fail(option, "must be a file name", str(path))
    if p.is_dir():
        raise _fail(option, "is a folder; give a file name", str(path))
    if not p.parent.is_dir():
        raise _fail(option, f"is in a folder that does not exist ({p.parent})", str(path))
    if suffixes and p.suffix.lower() not in suffixes:
        raise _fail(option, f"must end in {' or '.join(suffixes)}", str(path))
    return p


# --------------------------------------------------------------------------------------------
# every option checked where click parses it: one table of rules, one check
# --------------------------------------------------------------------------------------------

class Rule:
    """How one option's value is checked as it is parsed (see :data:`OPTION_RULES`).

    ``kind`` is ``"number"`` (finite float; ``positive``/``low``/``high`` bounds), ``"int"``
    (integer in [``low``, ``high``]), ``"text"`` (non-empty; one of ``choices`` when given),
    ``"file"`` (an output file:
    :func:`output_path` with ``suffixes``), ``"folder"`` (an output folder: not a file) or
    ``"any"`` (flags, choices typer checks). Input files are checked by their readers.
    """

    __slots__ = ("kind", "unit", "positive", "low", "high", "low_inclusive", "high_inclusive", "suffixes",
                 "choices")

    def __init__(self, kind: str = "number", *, unit: str = "", positive: bool = False,
                 low: Optional[float] = None, high: Optional[float] = None, low_inclusive: bool = True,
                 high_inclusive: bool = True, suffixes: tuple[str, ...] = (), choices: tuple[str, ...] = ()) -> None:
        self.kind, self.unit, self.positive, self.low, self.high = kind, unit, positive, low, high
        self.low_inclusive, self.high_inclusive = low_inclusive, high_inclusive
        self.suffixes, self.choices = suffixes, choices

    def check(self, value: Any, option: str) -> Any:
        """``value`` checked (one :class:`ParameterError` naming ``option`` otherwise)."""
        k = self.kind
        if k == "number":
            return check_number(value, option, unit=self.unit, positive=self.positive, low=self.low,
                                high=self.high, low_inclusive=self.low_inclusive, high_inclusive=self.high_inclusive)
        if k == "int":
            return count(value, option, int(self.low), int(self.high))
        text = str(value)
        if isinstance(value, Enum):
            return value
        if not text.strip():
            raise _fail(option, "must not be empty", text)
        if k == "text" and self.choices and text not in self.choices:
            raise _fail(option, f"must be one of {', '.join(self.choices)}", text)
        if k == "file":
            return output_path(Path(text), option, suffixes=self.suffixes)
        if k == "folder":
            p = Path(text)
            if p.exists() and not p.is_dir():
                raise _fail(option, "is a file; give a folder", text)
            return value
        return value


#: Upper bounds on the sizes a user may ask for, checked before anything is allocated (item 7 of
#: issue 15): grid points of a k1 sweep, frequencies of a map, Monte Carlo samples, bootstrap
#: resamples, laser positions of one acquisition, worker processes.
MAX_SWEEP_POINTS = 10_000
MAX_FREQUENCIES = 20_000
MAX_SAMPLES = 20_000
MAX_BOOTSTRAP = 10_000
MAX_POSITIONS = 10_000
MAX_WORKERS = 256

_STIFFNESS_MAX = 1e15  # N/m, the contact model's bound (nullspot.contact.MAX_STIFFNESS)
_OUT_NC = Rule("file", suffixes=(".nc",))

#: The rule of every option, by ``--name`` or, where one command differs, ``"COMMAND --name"``.
#: Options not listed: floats must be finite, text and paths must not be empty.
OPTION_RULES: dict[str, Rule] = {
    "--k1": Rule(unit="N/m", low=0.0, high=_STIFFNESS_MAX),
    "--k2": Rule(unit="N/m", low=0.0, high=_STIFFNESS_MAX),
    "--kcone": Rule(unit="N/m", positive=True, high=_STIFFNESS_MAX),
    "--kstar": Rule(unit="N/m", positive=True, high=_STIFFNESS_MAX),
    "--k2-ratio": Rule(low=0.0, high=1e3),
    "--c1": Rule(unit="N·s/m", low=0.0, high=1e3),
    "--c2": Rule(unit="N·s/m", low=0.0, high=1e3),
    "--psi-deg": Rule(unit="degrees", low=-90.0, high=90.0, low_inclusive=False, high_inclusive=False),
    "--tilt-deg": Rule(unit="degrees", low=-90.0, high=90.0, low_inclusive=False, high_inclusive=False),
    "--quasistatic-hz": Rule(unit="Hz", positive=True, high=1e9),
    "--overhang-width-ratio": Rule(low=0.0, high=100.0),
    "--spot-um": Rule(unit="µm", positive=True, high=1e4),
    "--slope-fraction": Rule(low=0.0, high=1.0, low_inclusive=False, high_inclusive=False),
    "--threshold-pm": Rule(unit="pm/V", positive=True),
    "--threshold-pct": Rule(unit="%", positive=True),
    "--target-rebound": Rule(low=0.0, high=1.0, low_inclusive=False, high_inclusive=False),
    "--f1-khz": Rule(unit="kHz", positive=True, high=1e6),
    "--f2-khz": Rule(unit="kHz", positive=True, high=1e6),
    "--fcr-khz": Rule(unit="kHz", positive=True, high=1e6),
    "--q1": Rule(positive=True, high=1e7),
    "--q2": Rule(positive=True, high=1e7),
    "--qcr": Rule(positive=True, high=1e7),
    "--f1-se-khz": Rule(low=0.0),  # standard errors: zero (none given) or positive
    "--f2-se-khz": Rule(low=0.0),
    "--fcr-se-khz": Rule(low=0.0),
    "--q1-se": Rule(low=0.0),
    "--qcr-se": Rule(low=0.0),
    "--tip-radius-nm": Rule(unit="nm", positive=True, high=1e6),
    "--reduced-modulus-gpa": Rule(unit="GPa", positive=True, high=1e4),
    "--friction-nn": Rule(unit="nN", low=0.0, high=1e6),
    "--noise-fm-per-rthz": Rule(unit="fm/√Hz", low=0.0, high=1e9),
    "--drift-per-hour": Rule(unit="per hour", low=-1.0, high=10.0),
    "--adaptive-tol-um": Rule(unit="µm", positive=True, high=1e4),
    "--origin-from-end-um": Rule(unit="µm", low=-1e4, high=1e4),
    "--scale-um-per-px": Rule(unit="µm/px", positive=True, high=1e6),
    "--side-scale-um-per-px": Rule(unit="µm/px", positive=True, high=1e6),
    "--seed": Rule("int", low=0, high=2**32 - 1),
    "--workers": Rule("int", low=1, high=MAX_WORKERS),
    "--samples": Rule("int", low=1, high=MAX_SAMPLES),
    "--bootstrap": Rule("int", low=0, high=MAX_BOOTSTRAP),
    "--n-frequencies": Rule("int", low=2, high=MAX_FREQUENCIES),
    "--fail-at-step": Rule("int", low=0, high=10**9),
    "--detection": Rule("text", choices=DETECTIONS),
    "--projection": Rule("text", choices=("axis", "cos")),
    "--drive": Rule("text", choices=("piezo", "electrostatic", "combined")),
    "calibrate-cone --vary": Rule("text", choices=("kcone", "k2")),
    "--out": _OUT_NC,
    "--png": Rule("file", suffixes=(".png",)),
    "acquire --out": Rule("folder"),
    "figures --out": Rule("folder"),
    "calibrate --out": Rule("file", suffixes=(".toml",)),
    "sem-measure --out": Rule("file", suffixes=(".toml",)),
    "sem-measure --stl": Rule("file", suffixes=(".stl",)),
    "report --out": Rule("file", suffixes=(".html", ".htm")),
    "fem3d --kstar": Rule(unit="N/m", low=1e2, high=1e9),  # the 3-D model's resonance search range
    "fem3d --stl": Rule("text"),  # an input file (read and checked by its reader)
}

_ANY = Rule("any")
_NUMBER = Rule("number")
_TEXT = Rule("text")


def option_rule(command: str, option: str, type_name: str = "text") -> Rule:
    """The :class:`Rule` of ``option`` in ``command`` (the default for its click type when unlisted)."""
    rule = OPTION_RULES.get(f"{command} {option}") or OPTION_RULES.get(option)
    if rule is not None:
        return rule
    return {"float": _NUMBER, "boolean": _ANY, "choice": _ANY}.get(type_name, _TEXT)


def check_parameters(command: str, params: list, ctx: Any) -> None:
    """Check every value the user gave ``command`` (``ctx.params``) against its rule; values
    left at their defaults are not rechecked. Raises one :class:`ParameterError` naming the option."""
    for param in params:
        name = param.name
        value = ctx.params.get(name)
        if value is None or getattr(param, "is_flag", False):
            continue
        source = ctx.get_parameter_source(name)
        if source is None or source.name not in ("COMMANDLINE", "ENVIRONMENT"):
            continue
        option = max(param.opts, key=len) if getattr(param, "opts", None) and param.opts[0].startswith("-") \
            else name.upper()
        rule = option_rule(command, option, param.type.name)
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            rule.check(v, option)


class CheckedGroup(TyperGroup):
    """The click group of the ``nullspot`` app: each command checks the options it was given
    (:func:`check_parameters`) before its body runs, whether it is run by :func:`nullspot.cli.main`
    or by typer's ``CliRunner``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        for name, cmd in self.commands.items():
            _checked(name, cmd)


def new_app(help: Optional[str] = None) -> typer.Typer:
    """A ``nullspot`` typer app: options checked as they are parsed (:class:`CheckedGroup`), no
    shell-completion options, no help for a bare call, plain tracebacks and plain help text. The
    one home of these settings: the ``nullspot`` app and the one-command app that runs a single
    command (:func:`nullspot.cli.main`) are both made here."""
    return typer.Typer(cls=CheckedGroup, add_completion=False, no_args_is_help=False,
                       pretty_exceptions_enable=False, rich_markup_mode=None, help=help)


def reject_empty(command: str, params: list, args: list[str]) -> None:
    """An empty value typed on the command line (``--opt ""``, ``--opt=``, a ``""`` argument) is an
    error naming the option, never a silent default (typer turns ``""`` into ``.`` for paths)."""
    takes_value = {}
    for p in params:
        if getattr(p, "is_flag", False) or not getattr(p, "opts", None) or not p.opts[0].startswith("-"):
            continue
        for o in p.opts:
            takes_value[o] = (max(p.opts, key=len), p)
    positional = [p for p in params if getattr(p, "opts", None) and not p.opts[0].startswith("-")]
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--":
            rest = args[i + 1:]
            if any(not r.strip() for r in rest):
                raise _fail(positional[0].name.upper() if positional else "an argument", "must not be empty", "")
            return
        opt, eq, val = a.partition("=")
        if a.startswith("-") and eq and opt in takes_value:
            value, i = val, i + 1
        elif a in takes_value:
            value, i = (args[i + 1] if i + 1 < len(args) else None), i + 2
            opt = a
        else:
            if not a.strip():
                raise _fail(positional[0].name.upper() if positional else "an argument", "must not be empty", a)
            i += 1
            continue
        if value is not None and not value.strip():
            raise _fail(takes_value[opt][0], "must not be empty", value)


def _checked(name: str, cmd: Any) -> None:
    if getattr(cmd, "_nullspot_checked", False):
        return
    body, parse = cmd.invoke, cmd.parse_args

    def parse_args(ctx: Any, args: list[str]) -> Any:
        reject_empty(name, cmd.params, list(args))
        return parse(ctx, args)

    def invoke(ctx: Any) -> Any:
        check_parameters(name, cmd.params, ctx)
        return body(ctx)

    cmd.parse_args, cmd.invoke = parse_args, invoke
    cmd._nullspot_checked = True


# --------------------------------------------------------------------------------------------
# the one parser of lab text: numbers separated by ':' (ranges, spans) or ',' (lists)
# --------------------------------------------------------------------------------------------

_RANGE_FORMS = {"lin": "START:STOP:N", "log": "MIN:MAX:N", "step": "START:STOP:STEP"}


def _fields(text: Any, option: str, sep: str, n: Optional[int], metavar: str, unit: str, example: str) -> list[str]:
    hint = f" e.g. {example}," if example else ""
    if not isinstance(text, str) or not text.strip():
        raise _fail(option, f"must be {metavar}{_unit(unit)},{hint} not empty", "" if text is None else text)
    parts = [p.strip() for p in text.split(sep)]
    if n is not None and len(parts) != n:
        raise ParameterError(f"{option} must be {metavar}{_unit(unit)},{hint} got {text!r}")
    return parts


def _floats(parts: list[str], text: str, option: str, metavar: str, unit: str, example: str) -> list[float]:
    try:
        return [float(p) for p in parts]
    except ValueError:
        hint = f" e.g. {example}," if example else ""
        raise ParameterError(f"{option} must be {metavar}{_unit(unit)},{hint} got {text!r}") from None


def parse_span(text: str, option: str, *, unit: str = "", positive: bool = False, low: Optional[float] = None,
               high: Optional[float] = None, metavar: str = "MIN:MAX", example: str = "") -> tuple[float, float]:
    """``"A:B"`` → ``(A, B)`` with A < B, both finite (and positive / inside [low, high])."""
    parts = _fields(text, option, ":", 2, metavar, unit, example)
    a, b = _floats(parts, text, option, metavar, unit, example)
    for v in (a, b):
        _check(v, option, text, unit=unit, positive=positive, low=low, high=high)
    names = metavar.split(":")
    if not b > a:
        raise _fail(option, f"is empty or inverted: needs {names[0]} < {names[-1]}", text)
    return a, b


def parse_range(text: str, option: str, form: str = "lin", *, unit: str = "", positive: bool = False,
                low: Optional[float] = None, high: Optional[float] = None, min_points: int = 2,
                max_points: int = MAX_POINTS, metavar: Optional[str] = None, example: str = "") -> "np.ndarray":
    """A grid typed as text, validated, as a numpy array.

    ``form`` is ``"lin"`` (START:STOP:N, ``linspace``), ``"log"`` (MIN:MAX:N, ``geomspace``; the
    bounds must be positive) or ``"step"`` (START:STOP:STEP, ``arange`` with STOP excluded). The
    bounds are finite (positive, inside [low, high] when asked), START < STOP (START = STOP only for
    a one-point grid), ``min_points ≤ N ≤ max_points`` (checked before allocating).
    """
    if form not in _RANGE_FORMS:
        raise ValueError(f"form must be one of {', '.join(_RANGE_FORMS)}, got {form!r}")
    metavar = metavar or _RANGE_FORMS[form]
    parts = _fields(text, option, ":", 3, metavar, unit, example)
    if form == "step":
        a, b, s = _floats(parts, text, option, metavar, unit, example)
    else:
        a, b = _floats(parts[:2], text, option, metavar, unit, example)
        try:
            n = int(parts[2])
        except ValueError:
            raise _fail(option, f"must be {metavar}{_unit(unit)} with an integer N", text) from None
    for v in (a, b):
        _check(v, option, text, unit=unit, positive=positive or form == "log", low=low, high=high)
    names = metavar.split(":")
    if form == "step":
        if not (math.isfinite(s) and s > 0):
            raise _fail(option, f"needs {names[2]} > 0", text)
        if not b > a:
            raise _fail(option, f"is empty or inverted: needs {names[0]} < {names[1]}", text)
        n = math.ceil((b - a) / s - 1e-9)
    elif not (b > a or (n == 1 and a == b)):
        raise _fail(option, f"is empty or inverted: needs {names[0]} < {names[1]}", text)
    if n < min_points:
        raise _fail(option, f"needs N ≥ {min_points} points", text)
    if n > max_points:
        raise _fail(option, f"asks for {n} points; at most {max_points}", text)
    import numpy as np

    if form == "lin":
        return np.linspace(a, b, n)
    if form == "log":
        return np.geomspace(a, b, n)
    return np.arange(a, b - 1e-9 * abs(s), s)


def parse_list(text: str, option: str, *, unit: str = "", positive: bool = False, low: Optional[float] = None,
               high: Optional[float] = None, separators: str = ",", count: Optional[int] = None,
               max_items: int = MAX_POINTS, metavar: str = "comma-separated numbers", example: str = "") -> list[float]:
    """``"A,B,C"`` → ``[A, B, C]`` (each finite, positive / inside [low, high] when asked); exactly
    ``count`` numbers when given. ``separators`` lists the accepted separator characters."""
    raw = text
    if isinstance(text, str):
        for c in separators[1:]:
            text = text.replace(c, separators[0])
    parts = [p for p in _fields(text, option, separators[0], None, metavar, unit, example) if p]
    if not parts:
        raise _fail(option, f"must be {metavar}{_unit(unit)}, not empty", raw)
    if count is not None and len(parts) != count:
        raise ParameterError(f"{option} must be {metavar}{_unit(unit)}{', e.g. ' + example if example else ''}, "
                             f"got {raw!r}")
    if len(parts) > max_items:
        raise _fail(option, f"lists {len(parts)} values; at most {max_items}", raw)
    vals = _floats(parts, raw, option, metavar, unit, example)
    for v in vals:
        _check(v, option, raw, unit=unit, positive=positive, low=low, high=high)
    return vals


def split_assignment(text: str, option: str, *, metavar: str = "FIELD=VALUE", example: str = "") -> tuple[str, str]:
    """``"FIELD=VALUE"`` → ``("FIELD", "VALUE")`` (both stripped, neither empty)."""
    key, sep, value = (text or "").partition("=")
    if not sep or not key.strip() or not value.strip():
        hint = f", e.g. {example}" if example else ""
        raise ParameterError(f"{option} must be {metavar}{hint}, got {text!r}")
    return key.strip(), value.strip()


# --------------------------------------------------------------------------------------------
# probe and contact selection shared by commands
# --------------------------------------------------------------------------------------------

def select_probe(name: Optional[str], path: Optional[Path], *, default: str = DEFAULT_PROBE,
                 option: str = "--probe") -> "Probe":
    """The probe of ``--probe NAME`` or ``--probe-file PATH`` (not both; neither → ``default``);
    ``option`` is how the name option was typed (``--base-probe`` for sem-measure)."""
    from .probe import load_probe, preset

    if name is not None and path is not None:
        raise ParameterError(f"give {option} or --probe-file, not both")
    if path is not None:
        return load_probe(path)
    try:
        return preset(name or default)
    except ParameterError as exc:
        raise ParameterError(f"{option}: {exc}") from None


def default_k2_ratio(model: str, k2_ratio: Optional[float]) -> float:
    """k2/k1 when none is given: the elastic-tip contact (1) for m4, frictionless (0) otherwise."""
    if k2_ratio is not None:
        return k2_ratio
    return 1.0 if model == "m4" else 0.0


# --------------------------------------------------------------------------------------------
# output
# --------------------------------------------------------------------------------------------

def fmt(value: Optional[float], spec: str = ".2f") -> str:
    """``format(value, spec)``, or ``—`` when the value is missing."""
    return "—" if value is None else format(value, spec)


#: The four operating points of Table 1 in their JSON keys and printed labels.
POINT_LABELS = {"d_ns": "D-NS", "s_ns": "S-NS", "d_esbs": "D-ESBS", "s_esbs": "S-ESBS"}


def echo_points(d: dict) -> None:
    """Print the table of the four operating points of an operating-points JSON document."""
    typer.echo(f"{'point':8s} {'x/L':>8s} {'from end (µm)':>14s} {'depth':>10s}  kind")
    for key, label in POINT_LABELS.items():
        p = d[key]
        typer.echo(f"{label:8s} {fmt(p['x_over_l'], '8.4f')} {fmt(p['from_end_um'], '14.2f')} "
                   f"{fmt(p['depth'], '10.2e')}  {p['kind']}")


def json_clean(obj: Any) -> Any:
    """A copy of ``obj`` that :func:`json.dumps` accepts with ``allow_nan=False``.

    NaN and ±inf → ``None``; numpy scalars and arrays → Python numbers and (nested) lists;
    complex → ``[re, im]``; tuples → lists; paths → strings; other objects with ``__float__`` → float.
    """
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, complex):
        return [json_clean(obj.real), json_clean(obj.imag)]
    if isinstance(obj, dict):
        return {(k if k is None or isinstance(k, (str, int, float, bool)) else str(json_clean(k))): json_clean(v)
                for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "tolist"):  # numpy scalar or array
        return json_clean(obj.tolist())
    if hasattr(obj, "__float__"):
        return json_clean(float(obj))
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def json_dumps(obj: Any, **kwargs: Any) -> str:
    """Valid JSON text of ``obj`` (see :func:`json_clean`); ``kwargs`` go to :func:`json.dumps`."""
    return json.dumps(json_clean(obj), allow_nan=False, **kwargs)


def echo_json(obj: Any, **kwargs: Any) -> None:
    """Print ``obj`` as one JSON document (what every ``--json`` prints)."""
    typer.echo(json_dumps(obj, **kwargs))


__all__ = [
    "CheckedGroup", "MAX_BOOTSTRAP", "MAX_FREQUENCIES", "MAX_POSITIONS", "MAX_SAMPLES", "MAX_SWEEP_POINTS",
    "MAX_WORKERS", "OPTION_RULES", "Rule", "check_parameters", "option_rule", "reject_empty",
    "DEFAULT_PROBE", "MAX_POINTS", "POINT_LABELS", "ConeModel", "ConeModelOpt", "JsonOpt", "ModelName",
    "ModelOpt", "OutOpt", "PngOpt", "ProbeFileOpt", "ProbeOpt", "QuietOpt", "SchedulerOpt", "WorkersOpt",
    "check_number", "count", "default_k2_ratio", "echo_json", "echo_points", "fmt", "fraction", "json_clean",
    "json_dumps", "output_path", "parse_list", "parse_range", "parse_span", "positive", "select_probe",
    "split_assignment", "new_app",
]


# ------------------------------------------------------------------------------------------------
# run finishers: what a sub-CLI offers to do with a finished run folder (``acquire --report``),
# registered by the module that owns it so the acquiring CLI never imports it


#: name → ``finisher(run_dir, *, probe, detection, spot_um, progress) -> Path``
RUN_FINISHERS: dict[str, Any] = {}


def register_run_finisher(name: str, finisher: Any) -> None:
    """Offer ``finisher`` under ``name`` (e.g. ``report``) to commands that end with a run folder."""
    RUN_FINISHERS[name] = finisher


def run_finisher(name: str, run_dir: Path, **kw: Any) -> Path:
    """Apply the registered finisher ``name`` to ``run_dir``; a clear error when none is registered."""
    if name not in RUN_FINISHERS:
        raise ParameterError(f"--{name}: no '{name}' command is registered in this nullspot")
    return RUN_FINISHERS[name](run_dir, **kw)
