"""The core imports only numpy: no edge package, no heavy module at import (fast start-up, one-way flow)."""

from __future__ import annotations

import json
import subprocess
import sys

CORE = ("nullspot", "nullspot.probe", "nullspot.contact", "nullspot.drive", "nullspot.errors", "nullspot.solver",
        "nullspot.response", "nullspot.resonance", "nullspot.minima", "nullspot.nulls", "nullspot.dho")
HEAVY = ("xarray", "pandas", "scipy", "matplotlib", "tqdm", "typer", "dask")
EDGES = ("nullspot.cli", "nullspot.studies", "nullspot.experiment", "nullspot.instrument", "nullspot.figures",
         "nullspot.fem3d", "nullspot.sem")


def test_core_modules_import_no_edge_and_no_heavy_module():
    code = (
        "import importlib, json, sys\n"
        f"for name in {CORE!r}:\n"
        "    importlib.import_module(name)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    loaded = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                       check=True).stdout)
    heavy = [m for m in loaded if m.split(".")[0] in HEAVY]
    edges = [m for m in loaded if any(m == e or m.startswith(e + ".") for e in EDGES)]
    assert not heavy, f"the core imports heavy modules at import time: {heavy}"
    assert not edges, f"the core imports edge packages: {edges}"


def test_version_is_read_without_importing_the_package_init():
    import nullspot
    from nullspot.response import _version

    assert _version() == nullspot.__version__
