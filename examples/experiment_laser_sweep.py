"""Laser sweep → D-NS, and PFM domain images → D-ESBS, on synthetic instrument files.

The files are written by the package's own writers from the solver (Multi75E-G, k* = 10 kN/m,
elastic tip), then read back and analysed exactly as real Asylum files would be. Run with an
output folder (default: a temporary one); with the real sample in ../shared it also runs on that.

    python examples/experiment_laser_sweep.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

from nullspot.experiment import analyze_contrast, analyze_sweep
from nullspot.experiment.figures import plot_contrast, plot_sweep
from nullspot.experiment.synthetic import synthetic_images, synthetic_sweep

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
sw = synthetic_sweep(out / "sweep", noise=0.03)
res = analyze_sweep([out / "sweep"])
d = res.dns
print(f"D-NS {d.position_um:.2f} µm, 95% CI [{d.ci_um[0]:.2f}, {d.ci_um[1]:.2f}] "
      f"(solver: {sw.d_ns_um:.2f} µm)")

im = synthetic_images(out / "images")
con, _ = analyze_contrast([out / "images"])
for k, zc in con.crossings.items():
    print(f"D-ESBS {k:8s} {zc.position:.2f} µm [{zc.ci[0]:.2f}, {zc.ci[1]:.2f}] "
          f"(solver: {im.d_esbs_um[k]:.2f} µm)")
print(f"gradient {con.gradient_pm_per_um['average']:+.3f} pm/µm = "
      f"{con.gradient_pct_per_um['average']:+.2f} %/µm; 4 µm spot: {con.spot_variation_pct['average']:.1f} %")
plot_sweep(res, out / "sweep.png", contrast=con)
plot_contrast(con, out / "contrast.png")
print(f"figures in {out}")

real = Path(__file__).resolve().parents[2] / "shared" / "data" / "laser_sweep_1000nN"
if real.is_dir():
    r = analyze_sweep([real])
    print(f"real sample: D-NS {r.dns.position_um:.2f} µm [{r.dns.ci_um[0]:.2f}, {r.dns.ci_um[1]:.2f}]")
