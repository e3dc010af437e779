"""
Fitting a sweep: k*, c1 and the stage origin from a spectrogram
===============================================================

:func:`nullspot.instrument.fit.fit_sweep` fits the beam model (m4) to a measured spectrogram — the
contact stiffness k*, the contact damping c1 and where the laser stage's origin sits on the lever —
and predicts the null and blind spots with intervals (``nullspot fit-sweep RUN_DIR/L4000nN``).
The sweep here comes from the virtual instrument, so the fitted k* can be compared with its truth.
If the fit fails, the page shows the error instead of a number.
"""

import json
import math
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns
from nullspot.experiment import spectrogram_from_files
from nullspot.experiment.io import find_log
from nullspot.instrument import VirtualConfig, VirtualInstrument, acquire
from nullspot.instrument.fit import fit_sweep

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
acquire(VirtualInstrument(VirtualConfig(seed=5)), [4000.0], np.arange(0.0, 34.0, 3.0), out / "run",
        tune_points=400, image_lines=8, image_points=64)
folder = out / "run" / "L4000nN"
spec, _ = spectrogram_from_files([str(folder)], log=find_log(folder))

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
mesh = ax.pcolormesh(spec.frequency / 1e3, spec.position, np.abs(spec.response), shading="auto")
fig.colorbar(mesh, label="|response|")
ax.set(xlabel="frequency (kHz)", ylabel="laser stage position (µm)", title="virtual sweep, 4000 nN")
fig.tight_layout()

# %%
# The fit (tolerant: the fitting code is being reworked; a failure is reported, not hidden).
try:
    result = fit_sweep(spec, ns.preset("multi75e-g"), origin_from_end_um=33.5).to_dict()
except Exception as exc:  # noqa: BLE001 - shown on the gallery page
    result = None
    print(f"fit-sweep failed: {type(exc).__name__}: {exc}")
if result is not None:
    truth = json.loads((out / "run" / "truth.json").read_text())["per_load"][0]
    print(f"fitted origin {result['parameters']['origin']['value']:.2f} µm from the end; "
          f"virtual instrument's k* {truth['k_star_n_per_m']:.0f} N/m")
    print(f"fitted k* (N/m): {math.exp(result['parameters']['log_k']['value']):.1f}")
