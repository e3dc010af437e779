"""
Model benchmark: m1–m4
======================

:func:`nullspot.studies.benchmark.four_model_benchmark` runs the four beam models of the paper
(m1 end contact, m2 cubic overhang, m3 two-segment rigid tip, m4 two-segment elastic tip) over k1
and lateral ratios k2/k1. With the paper's k_cone = 2 kN/m the m4 contact resonance saturates at
440 kHz (Fig. S16b).
"""

import matplotlib.pyplot as plt
import numpy as np

import nullspot as ns
from nullspot.studies.benchmark import four_model_benchmark

ds = four_model_benchmark(ns.preset("multi75e-g"), k1=np.logspace(2, 7, 11), ratios=(0.0, 1.0))

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
for model in ds.model.values:
    ax.semilogx(ds.k1, ds.f_cr_hz.sel(model=model, ratio=1.0) / 1e3, label=model)
ax.set(xlabel="k1 (N/m)", ylabel="f_CR (kHz)", title="k2 = k1")
ax.legend()
fig.tight_layout()

# %%
print(f"m4 f_CR at k1 = 1e7 N/m, k2 = k1 (kHz): {float(ds.f_cr_hz.sel(model='m4', ratio=1.0)[-1]) / 1e3:.2f}")
