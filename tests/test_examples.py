"""Every gallery example runs and ends by printing one number; each number is checked here against
an independent value: a closed-form limit, a paper number, a raw-file estimate or the virtual
instrument's ground truth (``truth.json``). Tolerances are stated with their physical reason."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SAMPLE = ROOT.parent / "shared" / "data" / "laser_sweep_1000nN"
BETA1_L = 1.8751040687119611  # first root of 1 + cos λ cosh λ = 0 (clamped-free)
BETA_PINNED = 3.9266023120479187  # first root of tan λ = tanh λ (clamped-pinned)
NUMBER = re.compile(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


def run_example(name: str, out: Path) -> tuple[float | None, str]:
    """Run ``examples/NAME.py OUT`` from the repository root; (the number on the last line, stdout)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), str(out)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"{name} failed:\n{r.stderr[-3000:]}"
    last = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else ""
    numbers = NUMBER.findall(last.split(":")[-1])
    return (float(numbers[0]) if len(numbers) == 1 else None), r.stdout


def needs(module: str):
    return pytest.mark.skipif(importlib.util.find_spec(module) is None, reason=f"needs {module} (extra not installed)")


def _spring_supported_khz(k1: float = 100.0, lever_k: float = 2.8) -> float:
    """First mode of a clamped beam with an end spring k1 (closed form):
    1 + cos λ cosh λ + (k1 L³/EI λ³)(sin λ cosh λ − cos λ sinh λ) = 0, k1 L³/EI = 3 k1/k, f = 75 kHz (λ/β₁L)²."""
    ratio = 3 * k1 / lever_k

    def eq(lam):
        return (1 + math.cos(lam) * math.cosh(lam)
                + ratio / lam**3 * (math.sin(lam) * math.cosh(lam) - math.cos(lam) * math.sinh(lam)))

    return 75.0 * (brentq(eq, BETA1_L, BETA_PINNED) / BETA1_L) ** 2


#: example -> (independent value, absolute tolerance); the reason for each is beside it
CLOSED_FORM = {
    # the preset's lever mass is derived from f_free = 75 kHz; the field's peak lies on a 0.05 kHz
    # grid and air damping (100 /s, Q ≈ 5000) shifts it by far less than that
    "solver_fields": (75.0, 0.05),
    # stiff contact, elastic tip: the apex is pinned, the D-NS sits on the tip (Δx = 10.9 µm from
    # the end); the remaining offset falls as 1/k* (0.01 µm at 1e6 N/m, so ≲ 0.01 µm at 1e7)
    "operating_points": (10.9, 0.01),
    # contact at the free end, no tilt, k1 = 1e8 N/m ≫ k = 2.8 N/m: clamped–pinned beam (the
    # finite-stiffness correction is ~k/k1 ≈ 3e-8)
    "stiffness_sweep": (75.0 * (BETA_PINNED / BETA1_L) ** 2, 0.03),
    # spring-supported lever (m1, no tilt, k1 = 100 N/m, no damping); tolerance: the map's 0.1 kHz grid
    "maps": (_spring_supported_khz(), 0.11),
    # paper, Fig. S16b: m4 with k_cone = 2 kN/m saturates at 440 kHz (quoted to 3 digits)
    "model_benchmark": (440.0, 0.5),
    # a pinned apex carries the D-NS with the tip: d(D-NS)/d(Δx) = 1 up to the 1/k* offset
    "geometry_design": (1.0, 0.01),
}


def test_every_example_is_tested():
    tested = set(CLOSED_FORM) | {n[5:] for n in globals() if n.startswith("test_") and n not in
                                 ("test_every_example_is_tested", "test_closed_form")}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


@pytest.mark.parametrize("name", sorted(CLOSED_FORM))
def test_closed_form(name, tmp_path):
    expected, tolerance = CLOSED_FORM[name]
    value, _ = run_example(name, tmp_path)
    assert value == pytest.approx(expected, abs=tolerance)


def _raw_tune(path: Path) -> np.ndarray:
    """(frequency, phase, amplitude) of an Igor-text tune, read with plain Python (independent reader)."""
    lines = path.read_text(encoding="latin-1").replace("\r\n", "\n").replace("\r", "\n").split("\n")
    rows = lines[lines.index("BEGIN") + 1:lines.index("END")]
    return np.array([[float(v) for v in row.split()] for row in rows])


@pytest.mark.skipif(not SAMPLE.is_dir(), reason="the shared sample sweep ../shared/data/laser_sweep_1000nN is absent")
def test_experiment_laser_sweep(tmp_path):
    # independent estimate: the phase-signed peak amplitude of each raw tune (the phase near the
    # peak flips by ~180° across the null), linearly interpolated between the two tunes that bracket
    # the sign change; the tunes are 10 and 15 µm apart, so allow the analysis' ~1 µm half-interval
    signed, positions = [], []
    for path in sorted(SAMPLE.glob("Tune_*.txt")):
        f, phase, amp = _raw_tune(path).T
        k = int(np.argmax(np.convolve(amp, np.ones(9) / 9, "same")))
        background = np.median(phase[:50])
        signed.append(amp[k] * np.sign(math.cos(math.radians(phase[k] - background - 90.0))))
        positions.append(int(re.search(r"_X(\d+)_", path.name)[1]) / 1000.0)
    order = np.argsort(positions)
    positions, signed = np.asarray(positions)[order], np.asarray(signed)[order]
    i = int(np.flatnonzero(np.diff(np.sign(signed)))[0])
    estimate = positions[i] + (positions[i + 1] - positions[i]) * signed[i] / (signed[i] - signed[i + 1])
    value, _ = run_example("experiment_laser_sweep", tmp_path)
    assert value == pytest.approx(estimate, abs=1.0)


def test_virtual_acquisition(tmp_path):
    # the virtual instrument's own D-NS (truth.json) against the analysis of its noisy files: the
    # 95 % interval half-width is ~0.13 µm at this noise, so 0.2 µm
    value, _ = run_example("virtual_acquisition", tmp_path)
    truth = json.loads((tmp_path / "run" / "truth.json").read_text())["per_load"][0]
    assert value == pytest.approx(truth["ns_um"], abs=0.2)


def test_fit_sweep(tmp_path):
    value, out = run_example("fit_sweep", tmp_path)
    assert value is not None, "fit_sweep printed no number: " + out.strip().splitlines()[-1]
    # the model fitted is the data's own model, with the lever's free resonance fitted too (issue #10):
    # k* is recovered within its own standard error along the (k*, f_free) valley (3σ)
    truth = json.loads((tmp_path / "run" / "truth.json").read_text())["per_load"][0]
    se = float(re.search(r"ln k\* standard error: ([0-9.eE+-]+)", out).group(1))
    assert 0 < se < 0.05
    assert abs(math.log(value / truth["k_star_n_per_m"])) <= 3 * se


@needs("ngsolve")
def test_fem3d_operating_points(tmp_path):
    # docs/fem3d.md: the 3-D D-NS agrees with the beam m4 whose k_cone matches the 3-D rebound
    # (8.4 kN/m) to 0.4 µm at k* ≥ 1e5 N/m
    import nullspot as ns

    beam = ns.operating_points(ns.preset("multi75e-g"),
                               ns.Contact.isotropic(1e5, tip_model="cone-full", cone_lateral_stiffness=8.4e3), "m4")
    value, _ = run_example("fem3d_operating_points", tmp_path)
    assert value == pytest.approx(beam.d_ns.from_end_um, abs=0.4)


@needs("skimage")
def test_sem_measurement(tmp_path):
    # rendered from Δx = 10.9 µm; the top view has 0.3 µm pixels: one pixel
    value, _ = run_example("sem_measurement", tmp_path)
    assert value == pytest.approx(10.9, abs=0.3)
