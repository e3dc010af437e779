"""
Acquisition on the virtual instrument
=====================================

:func:`nullspot.instrument.acquire` runs the paper's automated workflow (Fig. 3a) — at each load,
step the laser along the lever, record a tune and a domain image — on any
:class:`nullspot.instrument.Instrument`. The :class:`~nullspot.instrument.VirtualInstrument` is
built on the beam solver (Hertz load → k*, PPLN domains, spot, noise) and writes ``truth.json``
next to the files, so the analysis can be scored. Pass a folder to keep the run::

    python examples/virtual_acquisition.py RUN_DIR
"""

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from nullspot.experiment import analyze_load
from nullspot.instrument import VirtualConfig, VirtualInstrument, acquire

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
run = out / "run"
positions_um = np.arange(0.0, 31.0, 3.0)
acquire(VirtualInstrument(VirtualConfig(seed=1)), [1000.0], positions_um, run,
        tune_points=400, image_lines=8, image_points=64)
print(sorted(p.name for p in (run / "L1000nN").iterdir())[:4], "...")

# %%
# Analyse the run folder exactly as a real one (``nullspot analyze-load RUN_DIR``).
series = analyze_load(run)
sweep = series.sweeps[0]
dns = sweep.dns
spec = sweep.spectrogram
fig, ax = plt.subplots(figsize=(6, 3.5))
mesh = ax.pcolormesh(spec.frequency / 1e3, spec.position, spec.amplitude, shading="auto")
fig.colorbar(mesh, label="amplitude (V)")
ax.axhline(dns.position_um, color="w", ls="--", label="D-NS")
ax.set(xlabel="frequency (kHz)", ylabel="laser stage position (µm)", title="1000 nN")
ax.legend()
fig.tight_layout()
print(f"f_CR {series.f_cr_hz[0] / 1e3:.2f} kHz; D-NS 95 % interval [{dns.ci_um[0]:.2f}, {dns.ci_um[1]:.2f}] µm")

# %%
print(f"D-NS, laser stage position (µm): {dns.position_um:.3f}")
