"""The core imports only numpy: no edge package, no heavy module at import (fast start-up, one-way flow)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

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


_DASK_PROBE = """
import json, sys
first = sys.argv[1]
if first == "xarray":
    import xarray  # loaded before nullspot: patched at once
import numpy as np
import nullspot as ns
import xarray as xr
ds = xr.Dataset({"z": ("x", np.arange(3.0))}, coords={"x": [0.0, 0.5, 1.0]})
out = {"dask_array_after_dataset": "dask.array" in sys.modules}
import dask.array as da
a = xr.DataArray(da.zeros(4, chunks=2), dims="x")  # dask arrays, once imported, are still dask arrays
out["chunks"] = [list(c) for c in a.chunks]
out["lazy"] = type(a.variable._data).__module__.startswith("dask")
print(json.dumps(out))
"""


@pytest.mark.parametrize("first", ["nullspot", "xarray"])
def test_first_dataset_does_not_import_dask_array(first):
    # xarray's first Dataset imported dask.array (0.4 s CPU) to ask whether the data were dask arrays;
    # nullspot answers "none" until dask.array is imported (nullspot._lazy_dask), and dask arrays still work
    pytest.importorskip("dask.array")
    r = subprocess.run([sys.executable, "-c", _DASK_PROBE, first], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out == {"dask_array_after_dataset": False, "chunks": [[2, 2]], "lazy": True}
