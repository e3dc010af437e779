"""Benchmark: start-up CPU of the command line (issue #13 targets: ``nullspot --help`` ≤ 0.25 s,
``nullspot operating-points`` end to end ≤ 0.4 s of CPU).

Each command runs N times as a fresh process (``python -m nullspot.cli …``); the CPU of each run is
the user + system time of the finished child (``resource.getrusage(RUSAGE_CHILDREN)``). Printed:
min / median / max, with yardsticks run in the same process: the bare interpreter, ``import typer``
and ``import numpy`` (what any typer command and any computing command must pay).

``--old-src DIR`` also runs an older source tree (e.g. ``git archive main src | tar -x -C DIR``)
with ``PYTHONPATH=DIR/src``, pair by pair, and prints the ratio new/old.

Figures measured on the team machine (2 cores shared by ~8 engineers, load average 9–13: every
figure is inflated by contention; read the ratios), medians:

==========================  ====================  ======================  ====================
                            before: main 28ed257  before: same tree,      after (this change)
                            typer 0.29 + pydantic typer 0.28 (--old-src)  typer 0.28
==========================  ====================  ======================  ====================
python -c pass              0.02 s                0.02 s                  0.02 s
import typer                0.13 s (0.42 s with   0.11 s                  0.11 s
                            typer._adapters)
import numpy                0.19 s                0.17 s                  0.17 s
nullspot --help             2.6 s (3 runs)        2.19 s                  0.150 s  (ratio 0.072)
nullspot operating-points   2.8 s (3 runs)        2.11 s                  0.357 s  (ratio 0.175)
==========================  ====================  ======================  ====================

"before: main" was timed with ``/usr/bin/time -f %U+%S`` over 3 runs; the other two columns are
this script (7 runs, bytecode cached). With ``--no-bytecode-cache`` (an editable install under
PYTHONDONTWRITEBYTECODE=1, as on the team machine, recompiles nullspot at every start) the same
commands take 0.26 s and 0.45 s. What operating-points still spends: python + typer ≈ 0.11 s,
numpy ≈ 0.17 s (any computing command pays it), the core's import (solver/_series set-up) and one
``operating_points`` call (issue #13 asks ≤ 2 ms for it) — the CLI itself (kit, registration,
building the one invoked command) is ≈ 0.03 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile


def child_cpu(cmd: list[str], env: dict) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {r.stderr.strip()}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def stats(ts: list[float]) -> str:
    return f"min {min(ts):6.3f}  median {statistics.median(ts):6.3f}  max {max(ts):6.3f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", "--runs", type=int, default=7)
    ap.add_argument("--old-src", help="older source tree to compare with (its src/ goes on PYTHONPATH)")
    ap.add_argument("--no-bytecode-cache", action="store_true",
                    help="keep PYTHONDONTWRITEBYTECODE as it is (an editable install then recompiles nullspot "
                         "at every start); by default the runs use a private bytecode cache, as an installed package does")
    args = ap.parse_args()
    py = sys.executable
    # the environment a user's shell has: no BLAS thread count (a benchmark shell often sets one, and
    # OpenBLAS's default, one spinning thread per CPU, cost `operating-points` ~0.15 s CPU here)
    base_env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    if not args.no_bytecode_cache:
        base_env.pop("PYTHONDONTWRITEBYTECODE", None)
        base_env["PYTHONPYCACHEPREFIX"] = cache_dir = tempfile.mkdtemp(prefix="nullspot-pycache-")
    try:
        run(args, py, base_env)
    finally:
        if not args.no_bytecode_cache:
            shutil.rmtree(cache_dir, ignore_errors=True)


def run(args: argparse.Namespace, py: str, base_env: dict) -> None:
    yardsticks = {"python -c pass": [py, "-c", "pass"], "import typer": [py, "-c", "import typer"],
                  "import numpy": [py, "-c", "import numpy"]}
    commands = {"nullspot --help": [py, "-m", "nullspot.cli", "--help"],
                "nullspot operating-points": [py, "-m", "nullspot.cli", "operating-points"]}
    old_env = None
    if args.old_src:
        old_env = dict(base_env, PYTHONPATH=os.path.join(os.path.abspath(args.old_src), "src"))
    for cmd in (*yardsticks.values(), *commands.values()):  # warm the file cache and .pyc files
        child_cpu(cmd, base_env)
        if old_env is not None and cmd in commands.values():
            child_cpu(cmd, old_env)
    cache = "no bytecode cache" if args.no_bytecode_cache else "bytecode cached"
    print(f"CPU seconds (user + system) of a fresh process, {args.runs} runs each, {cache}")
    for name, cmd in yardsticks.items():
        print(f"{name:27s} {stats([child_cpu(cmd, base_env) for _ in range(args.runs)])}")
    floor = statistics.median(child_cpu(yardsticks["import typer"], base_env) for _ in range(args.runs))
    targets = {"nullspot --help": 0.25, "nullspot operating-points": 0.4}
    for name, cmd in commands.items():
        new, old = [], []
        for _ in range(args.runs):
            new.append(child_cpu(cmd, base_env))
            if old_env is not None:
                old.append(child_cpu(cmd, old_env))
        med = statistics.median(new)
        line = (f"{name:27s} {stats(new)}   target ≤ {targets[name]:g} s: {'OK' if med <= targets[name] else 'OVER'}"
                f"   {med / floor:4.1f} x import typer")
        if old:
            ratio = statistics.median(a / b for a, b in zip(new, old))
            line += f"   new/old {ratio:5.3f} (old median {statistics.median(old):.3f} s)"
        print(line)


if __name__ == "__main__":
    main()
