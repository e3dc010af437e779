"""Mutated instrument files for the mutation suite (issue #15): each generator copies a clean
folder and damages one thing the way a disk, a transfer, an editor or a careless script would.

A mutant is judged by :func:`judge` from what the CLI did with it: analysed to within the clean
result's interval (``correct``), the damaged file skipped and named (``named``), refused with one
``error:`` line (``refused``) — or a traceback, several error lines, or a confident answer outside
the clean interval without naming the damage (``failed``).
"""

from __future__ import annotations

import csv
import io
import json
import shutil
import traceback
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

CR = b"\r"


# --------------------------------------------------------------------------------------------
# running the CLI on a mutant and judging the outcome


@dataclass
class Outcome:
    category: str
    name: str
    verdict: str  # correct | named | refused | failed
    detail: str


def run_cli(args: list[str]) -> tuple[int | None, str, str, str | None]:
    """(exit code, stdout, stderr, traceback text or None) of ``nullspot ARGS`` in-process."""
    from nullspot.cli import main

    out, err = io.StringIO(), io.StringIO()
    try:
        with redirect_stdout(out), redirect_stderr(err):
            rc = main(args)
    except BaseException:  # noqa: BLE001 - any escape is a traceback the user would see
        return None, out.getvalue(), err.getvalue(), traceback.format_exc()
    return rc, out.getvalue(), err.getvalue(), None


def judge(category: str, name: str, args: list[str], clean_ci: tuple[float, float], key: Callable,
          damaged: list[str], *, must_be_correct: bool = False) -> Outcome:
    """Run the CLI (``args`` must include ``--json``) and judge it against the clean interval.

    ``key(d)`` → the estimate in the JSON (None if absent); ``damaged``: file names whose mention
    in ``skipped`` or ``warnings`` counts as "named". ``must_be_correct``: only ``correct`` passes.
    """
    rc, out, err, tb = run_cli(args)
    if tb is not None:
        return Outcome(category, name, "failed", "traceback: " + tb.strip().splitlines()[-1])
    errors = [ln for ln in err.splitlines() if ln.startswith("error:")]
    if rc != 0:
        if len(errors) == 1 and not any(ln.startswith("Traceback") for ln in err.splitlines()):
            verdict = "failed" if must_be_correct else "refused"
            return Outcome(category, name, verdict, errors[0])
        return Outcome(category, name, "failed", f"exit {rc} with {len(errors)} error lines: {err[:200]!r}")
    try:
        d = json.loads(out)
    except json.JSONDecodeError as exc:
        return Outcome(category, name, "failed", f"exit 0 but not JSON ({exc})")
    x = key(d)
    inside = x is not None and clean_ci[0] <= x <= clean_ci[1]
    mentioned = " ".join([json.dumps(d.get("skipped", [])), json.dumps(d.get("warnings", []))])
    named = any(n in mentioned for n in damaged)
    if inside:
        return Outcome(category, name, "correct", f"{x:.4g} inside [{clean_ci[0]:.4g}, {clean_ci[1]:.4g}]"
                                                  + (" (damaged file named)" if named else ""))
    if named and not must_be_correct:
        return Outcome(category, name, "named", f"{x} with the damaged file named")
    return Outcome(category, name, "failed", f"{x} outside [{clean_ci[0]:.4g}, {clean_ci[1]:.4g}], "
                                             f"damage not named (warnings {d.get('warnings')})")


def table(outcomes: list[Outcome]) -> str:
    """Per-category counts: tried / correct (of which the damaged file was also named) / named
    (answer outside the clean interval, damaged file skipped and named) / refused / failed."""
    cats: dict[str, dict[str, int]] = {}
    for o in outcomes:
        c = cats.setdefault(o.category, dict(tried=0, correct=0, also=0, named=0, refused=0, failed=0))
        c["tried"] += 1
        c[o.verdict] += 1
        c["also"] += o.verdict == "correct" and o.detail.endswith("(damaged file named)")
    lines = [f"{'category':28s} tried correct(named too) named refused failed"]
    for k, c in cats.items():
        lines.append(f"{k:28s} {c['tried']:5d} {c['correct']:7d} ({c['also']:3d})   {c['named']:5d} "
                     f"{c['refused']:7d} {c['failed']:6d}")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# generators: each returns (folder of the mutant, names of the damaged files)


def copy(clean: Path, dest: Path) -> Path:
    shutil.rmtree(dest, ignore_errors=True)
    shutil.copytree(clean, dest)
    return dest


def data_lines(raw: bytes) -> tuple[list[bytes], int, int]:
    """Lines of an Igor-text tune (any line ending) and the index range of its data rows."""
    lines = raw.replace(b"\r\n", b"\r").replace(b"\n", b"\r").split(CR)
    i0 = lines.index(b"BEGIN") + 1
    i1 = lines.index(b"END")
    return lines, i0, i1


def spike(raw: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    """One sample of one column changed: amplitude + up to 5 V, × 10–10⁴, or a random phase."""
    lines, i0, i1 = data_lines(raw)
    header = lines[i0 - 2].decode().split("\t")[1:]
    k = int(rng.integers(i0, i1))
    cells = lines[k].decode().split("\t")
    kind = rng.choice(["amplitude +", "amplitude ×", "phase"])
    ia, ip = 1 + header.index("Amp"), 1 + header.index("Phase")
    if kind == "amplitude +":
        cells[ia] = repr(float(cells[ia]) + float(rng.uniform(0.01, 5.0)))
    elif kind == "amplitude ×":
        cells[ia] = repr(float(cells[ia]) * float(10 ** rng.uniform(1, 4)))
    else:
        cells[ip] = repr(float(rng.uniform(-180, 180)))
    lines[k] = "\t".join(cells).encode()
    return CR.join(lines), f"{kind} at sample {k - i0}"


def truncate(raw: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    n = int(rng.integers(1, len(raw) - 1))
    return raw[:n], f"cut at byte {n} of {len(raw)}"


def flip_byte(raw: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    b = bytearray(raw)
    i = int(rng.integers(0, len(b)))
    b[i] ^= 1 << int(rng.integers(0, 8))
    return bytes(b), f"bit flipped at byte {i}"


ENCODINGS: dict[str, Callable[[bytes], bytes]] = {
    "LF line endings": lambda r: r.replace(CR, b"\n"),
    "CRLF line endings": lambda r: r.replace(CR, b"\r\n"),
    "UTF-8 BOM": lambda r: b"\xef\xbb\xbf" + r,
    "UTF-16": lambda r: r.decode("latin-1").encode("utf-16"),
    "cp1252 µ in the note": lambda r: r.replace(b'X Note Amp, "', b'X Note Amp, "Comment: 5 \xb5m\\r', 1),
}


def _columns(raw: bytes, fn: Callable[[list[list[str]]], list[list[str]]]) -> bytes:
    lines, i0, i1 = data_lines(raw)
    rows = [lines[i0 - 2].decode().split("\t")] + [ln.decode().split("\t") for ln in lines[i0:i1]]
    rows = fn(rows)
    lines[i0 - 2] = "\t".join(rows[0]).encode()
    lines[i0:i1] = ["\t".join(r).encode() for r in rows[1:]]
    return CR.join(lines)


def _drop(name):
    def fn(rows):
        j = rows[0].index(name)
        return [r[:j] + r[j + 1:] for r in rows]
    return fn


def _reorder(rows):
    # WAVES Frequency Phase Amp → WAVES Amp Frequency Phase
    return [[r[0], r[3], r[1], r[2]] for r in rows]


def _extra(rows):
    return [r + (["Drive"] if i == 0 else ["1.5"]) for i, r in enumerate(rows)]


def _rename(rows):
    return [[c.replace("Amp", "Amplitude") for c in rows[0]]] + rows[1:]


COLUMNS: dict[str, Callable[[bytes], bytes]] = {
    "phase column missing": lambda r: _columns(r, _drop("Phase")),
    "amplitude column missing": lambda r: _columns(r, _drop("Amp")),
    "columns reordered": lambda r: _columns(r, _reorder),
    "extra column": lambda r: _columns(r, _extra),
    "amplitude column renamed": lambda r: _columns(r, _rename),
}


def _log_rows(path: Path) -> list[list[str]]:
    return list(csv.reader(path.read_text().splitlines()))


def _write_rows(path: Path, rows: list[list[str]]) -> None:
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)


def _negate(v: str) -> str:
    return v if float(v) == 0 else repr(-float(v))


LOGS: dict[str, Callable[[list[list[str]], np.random.Generator], list[list[str]]]] = {
    "log row deleted": lambda rows, rng: rows[:6] + rows[7:],
    "log last row deleted": lambda rows, rng: rows[:-1],
    "log rows shuffled": lambda rows, rng: [rows[0]] + [rows[1:][i] for i in rng.permutation(len(rows) - 1)],
    "log positions negated": lambda rows, rng: [rows[0]] + [[_negate(r[0])] + r[1:] for r in rows[1:]],
    "log positions in nm": lambda rows, rng: [rows[0]] + [[repr(float(r[0]) * 1e3)] + r[1:] for r in rows[1:]],
    "log positions offset 1 µm": lambda rows, rng: [rows[0]] + [[repr(float(r[0]) + 1)] + r[1:] for r in rows[1:]],
    "log without position column": lambda rows, rng: [r[1:] for r in rows],
    "log position cell empty": lambda rows, rng: [rows[0]] + [([""] + r[1:] if i == 10 else r) for i, r in enumerate(rows[1:])],
    "log position cell text": lambda rows, rng: [rows[0]] + [(["ten"] + r[1:] if i == 10 else r) for i, r in enumerate(rows[1:])],
    "log duplicate positions": lambda rows, rng: [rows[0]] + [(["0"] + r[1:] if i == 10 else r) for i, r in enumerate(rows[1:])],
    "log header only": lambda rows, rng: rows[:1],
    "log ragged row": lambda rows, rng: rows[:3] + [rows[3][:-2]] + rows[4:],
    "log columns reordered": lambda rows, rng: [r[::-1] for r in rows],
}


def mutate_log(folder: Path, name: str, rng: np.random.Generator) -> Path:
    log = next(folder.glob("*[Ll]og*.csv"))
    _write_rows(log, LOGS[name](_log_rows(log), rng))
    return log
