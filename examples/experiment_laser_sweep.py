"""
Experiment analysis: the D-NS of a real laser sweep
===================================================

:func:`nullspot.experiment.analyze_sweep` reads Asylum Igor-text tunes and the sweep log, builds
the spectrogram, fits the resonance of each tune (a damped harmonic oscillator with a complex
background) and locates the D-NS as the zero of the signed resonant response, with a 95 %
interval. This runs on the shared sample sweep (a Multi75E-G on PPLN at 1000 nN, three positions)
found at ``../shared/data/laser_sweep_1000nN`` relative to the working directory; without it the
page says so and prints nothing to check.
"""

from pathlib import Path

import matplotlib.pyplot as plt

from nullspot.experiment import analyze_sweep

candidates = [Path("../shared/data/laser_sweep_1000nN"), Path("../../shared/data/laser_sweep_1000nN")]
folder = next((p for p in candidates if p.is_dir()), None)
if folder is None:
    print("the sample sweep ../shared/data/laser_sweep_1000nN is not here: nothing to analyse")
else:
    result = analyze_sweep([folder])
    branches = result.branches
    print(branches.data_vars)

# %%
# The signed resonant response changes sign at the D-NS.
if folder is not None:
    dns = result.dns
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for tune_position, row in zip(result.spectrogram.position.values, result.spectrogram.amplitude.values):
        ax.plot(result.spectrogram.frequency / 1e3, row, label=f"{tune_position:.0f} µm")
    ax.set(xlabel="frequency (kHz)", ylabel="amplitude (V)", title="Multi75E-G on PPLN, 1000 nN")
    ax.legend(title="laser position")
    fig.tight_layout()
    print(f"95 % interval [{dns.ci_um[0]:.2f}, {dns.ci_um[1]:.2f}] µm; inside the measured span: {dns.inside_span}")
    print(f"D-NS, laser stage position (µm): {dns.position_um:.3f}")
