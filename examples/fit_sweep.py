"""
Fitting a sweep: k*, c1, f_free and the stage origin from a spectrogram
=======================================================================

:func:`nullspot.instrument.fit.fit_sweep` fits the beam model (m4) to a measured spectrogram — the
contact stiffness k*, the contact damping c1, the lever's free resonance and where the laser
stage's origin sits on the lever — and predicts the null and blind spots with intervals
(``nullspot fit-sweep RUN_DIR/L1000nN``). The sweep here comes from the virtual instrument, so the
fitted k* can be compared with its truth. A fit that fails says why (``ok``/``reasons``).
"""

import json
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns
from nullspot.instrument import VirtualInstrument, acquire
from nullspot.instrument.virtual import realistic_config
from nullspot.instrument.fit import fit_sweep, load_sweep

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
# the virtual instrument calibrated to real Asylum tunes (docs/virtual_instrument.md), contact drift off
acquire(VirtualInstrument(realistic_config(seed=5, stiffness_drift_per_um=0.0)), [1000.0], np.arange(0.0, 29.0, 3.0),
        out / "run", image_lines=8, image_points=64)
folder = out / "run" / "L1000nN"
spec = load_sweep([folder])  # as `nullspot fit-sweep`: metres through the log's (drifting) InvOLS

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
mesh = ax.pcolormesh(spec.frequency / 1e3, spec.position, np.abs(spec.response), shading="auto")
fig.colorbar(mesh, label="|response|")
ax.set(xlabel="frequency (kHz)", ylabel="laser stage position (µm)", title="virtual sweep, 1000 nN")
fig.tight_layout()

# %%
# The fit judges itself: ``ok`` is false, with the reasons, when it does not describe the data.
from nullspot.instrument.fit import plot_fit

fit = fit_sweep(spec, ns.preset("multi75e-g"))
result = fit.to_dict()
truth = json.loads((out / "run" / "truth.json").read_text())["per_load"][0]
print(f"ok = {result['ok']} {result['reasons']}; chi2_r = {result['chi2_reduced']:.3f}")
print(f"fitted origin {result['origin_from_end_um']:.2f} µm from the end; "
      f"virtual instrument's k* {truth['k_star_n_per_m']:.0f} N/m")
plot_fit(fit, spec, out / "fit.png")
print(f"ln k* standard error: {result['stderr']['ln_k_0']:.4g}")
print(f"fitted k* (N/m): {result['k_star_n_per_m']:.1f}")
