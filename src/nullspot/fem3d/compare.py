"""Comparisons of the 3-D model with the beam model (issue #6).

(a) :func:`beam_agreement` — a slender lever with a short, stiff tip (ν = 0, so that 3-D
    elasticity has the Euler–Bernoulli bending stiffness E w t³/12 = k L³/3; the beam gets the
    tip's mass) against the rigid-tip two-segment beam (m3, k1 = k2 = k*): free resonance, f_CR,
    the on-resonance mode shape, D-NS/S-NS and — with the beam's parallel-plate load applied in
    3-D — D-ESBS/S-ESBS, at two mesh levels.
(b) :func:`calibrate_cone_to_fem` — the k_cone for which the beam model's (m4, full cone) rebound
    equals the 3-D rebound (the paper's Fig. S10a procedure).
(c) :func:`separation_vs_kstar` — D-NS − D-ESBS versus k* in 3-D with the cone's share of the
    electrostatic traction on and off, next to the beam model's.
(d) :func:`f_cr_limits` — where the 3-D f_CR departs from the beam's: the same probe with the
    lateral springs removed (frictionless, against m3 with k2 = 0; with ν = 0.28 and ν = 0), with a
    rigid tip (against m3, k1 = k2 = k*) and as built (against m4), the beam's rigid tip reaching
    H + t/2 below its axis as the 3-D apex does.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..contact import Contact
from ..nulls import operating_points
from ..probe import Probe, preset
from .geometry import ProbeGeometry
from .mechanics import ContactSprings, Material
from .model import FEMModel, peak_memory_mb

#: Stated tolerances of comparison (a) per mesh level: relative error of the free resonance,
#: |Δx/L| of interior nulls found by both models, max |Δ| of the normalised on-resonance |z|
#: profile — these shrink with refinement — and the relative f_CR error in contact, whose floor
#: (≈ 0.7 % at k* = 1 kN/m) is a model difference, not a discretisation error: the 3-D tip is
#: attached over its base and its apex is H + t/2 below the mid-plane, which a rigid beam tip of a
#: single height cannot represent exactly (H vs H + t/2 brackets the 3-D f_CR).
AGREEMENT_TOLERANCE = {
    "coarse": {"f_free_rel": 3e-3, "null_x_over_l": 4e-3, "shape": 1e-2, "f_cr_rel": 1e-2},
    "default": {"f_free_rel": 5e-4, "null_x_over_l": 2e-3, "shape": 5e-3, "f_cr_rel": 1e-2},
    "fine": {"f_free_rel": 5e-4, "null_x_over_l": 2e-3, "shape": 5e-3, "f_cr_rel": 1e-2},
}


def slender_probe(base: Probe | None = None) -> Probe:
    """The Multi75E-G lever with a short tip (H = 4 µm, the overhang stays 1.9 µm above the sample)."""
    base = preset("multi75e-g") if base is None else base
    return base.replace(tip_height=4e-6, name=f"{base.name}-short-tip")


def beam_agreement(k_stars=(100.0, 1000.0), mesh: str | float = "default", probe: Probe | None = None,
                   tip_half_angle_deg: float = 35.0) -> dict:
    """Comparison (a) at one mesh level: 3-D (ν = 0, parallel-plate load) vs beam m3."""
    t0 = time.perf_counter()
    probe = slender_probe() if probe is None else probe
    geo = ProbeGeometry.from_probe(probe, tip_half_angle=math.radians(tip_half_angle_deg))
    mat = Material(poisson=0.0)
    fem = FEMModel(probe, geometry=geo, mesh=mesh, material=mat, field="parallel-plate")
    rho = probe.lever_mass / geo.lever_volume()
    # the beam is its neutral axis: its rigid tip reaches H + t/2 below it (H is measured from the
    # underside in 3-D); the parallel-plate load uses the same (mid-plane) gap
    beam_probe = probe.replace(tip_mass=rho * geo.tip_volume(), tip_height=probe.tip_height + geo.thickness / 2)
    free = fem.contact(ContactSprings(0, 0, 0, 0, 0, 0))
    f_free = float(free.ritz.eigenfrequencies_hz[0])
    from ..resonance import eigenfrequencies
    from ..solver import BeamModel

    f_free_beam = float(np.ravel(eigenfrequencies(BeamModel(beam_probe, Contact(normal_stiffness=0.0), "m3")))[0])
    rows = []
    for k in k_stars:
        c = fem.contact(float(k))
        o = c.operating_points()
        b = operating_points(beam_probe, Contact.isotropic(float(k)), "m3")
        # mode shape at the respective f_CR, normalised by max |z|
        import nullspot as ns

        ds3 = c.solve([o.resonance.frequency])
        xb = ds3.x.values
        dsb = ns.solve(beam_probe, Contact.isotropic(float(k)), ns.Drive.piezo(3e-12), [b.resonance.frequency], xb, "m3",
                       orders=(0,))
        z3 = np.abs(ds3.z.values[0])
        zb = np.abs(dsb.z.values[0])
        shape = float(np.max(np.abs(z3 / z3.max() - zb / zb.max())))
        row = {"k_star": float(k), "f_cr_fem_hz": o.resonance.frequency, "f_cr_beam_hz": b.resonance.frequency,
               "f_cr_rel": o.resonance.frequency / b.resonance.frequency - 1, "shape_max_abs": shape,
               "rebound_fem": o.rebound, "rebound_beam": b.rebound}
        for key in ("d_ns", "s_ns", "d_esbs", "s_esbs"):
            p3, pb = getattr(o, key), getattr(b, key)
            row[f"{key}_fem"] = p3.x_over_l
            row[f"{key}_beam"] = pb.x_over_l
            row[f"{key}_kind"] = f"{p3.kind}/{pb.kind}"
            row[f"{key}_dx_over_l"] = (p3.x_over_l - pb.x_over_l) if p3.kind == pb.kind == "interior" else math.nan
        rows.append(row)
    tol = AGREEMENT_TOLERANCE.get(mesh if isinstance(mesh, str) else "default", AGREEMENT_TOLERANCE["default"])
    worst = {
        "f_free_rel": abs(f_free / f_free_beam - 1),
        "f_cr_rel": max(abs(r["f_cr_rel"]) for r in rows),
        "null_x_over_l": max([abs(r[f"{k}_dx_over_l"]) for r in rows for k in ("d_ns", "s_ns", "d_esbs", "s_esbs")
                              if math.isfinite(r[f"{k}_dx_over_l"])] or [0.0]),
        "shape": max(r["shape_max_abs"] for r in rows),
    }
    return {"mesh": mesh, "tolerance": tol, "worst": worst, "within_tolerance": all(worst[k] <= tol[k] for k in tol),
            "f_free_fem_hz": f_free, "f_free_beam_hz": f_free_beam, "f_free_rel": f_free / f_free_beam - 1,
            "rows": rows, "n_dofs": free.system.n_dofs, "n_elements": fem.m3d.n_elements,
            "seconds": time.perf_counter() - t0, "peak_memory_mb": peak_memory_mb()}


def calibrate_cone_to_fem(probe: Probe | None = None, k_star: float = 1e5, mesh: str | float = "default",
                          model: FEMModel | None = None) -> dict:
    """Comparison (b): the beam's k_cone (m4, full cone) whose rebound equals the 3-D rebound at k*."""
    from ..studies.calibration import calibrate_cone

    probe = preset("multi75e-g") if probe is None else probe
    fem = FEMModel(probe, mesh=mesh) if model is None else model
    o = fem.contact(float(k_star)).operating_points()
    cal = calibrate_cone(probe, o.rebound, float(k_star), "kcone")  # raises when no k_cone gives it
    return {"k_star": float(k_star), "rebound_fem": o.rebound, "k_cone_n_per_m": cal["value_n_per_m"],
            "rebound_beam": cal["rebound"], "beam_d_ns_from_end_um": cal["d_ns_from_end_um"],
            "beam_d_esbs_from_end_um": cal["d_esbs_from_end_um"], "fem_d_ns_from_end_um": o.d_ns.from_end_um,
            "fem_d_esbs_from_end_um": o.d_esbs.from_end_um, "fem_f_cr_hz": o.resonance.frequency,
            "mesh": str(fem.mesh_level), "n_dofs": o.info["n_dofs"]}


def separation_vs_kstar(probe: Probe | None = None, k_stars=(1e3, 1e4, 1e5, 1e6), mesh: str | float = "default",
                        k_cone: float = 2e3, model: FEMModel | None = None, match_k_star: float = 1e5):
    """Comparison (c): the 3-D model versus k* next to the beam model, as one labelled Dataset.

    3-D (dims ``k_star``, ``cone_field`` = 1 on / 0 off): ``d_ns_from_end_um``, ``d_esbs_from_end_um``
    (NaN where the minimum is not interior), ``separation_um`` (D-NS − D-ESBS), ``f_cr_hz``,
    ``rebound``; ``mode_shape`` (``k_star``, ``x_over_l``): |z|/max|z| at f_CR along the lever.
    Beam model m4 (dims ``k_star``, ``beam_k_cone``): the same observables with the paper's
    k_cone (``k_cone``, 2 kN/m) and with the k_cone that reproduces the 3-D rebound at
    ``match_k_star`` (:func:`~nullspot.fem3d.model.rebound_matched_cone`).
    """
    import xarray as xr

    from .model import rebound_matched_cone

    probe = preset("multi75e-g") if probe is None else probe
    fem = FEMModel(probe, mesh=mesh) if model is None else model
    ks = np.asarray(k_stars, float)
    shape = (ks.size, 2)
    dns, desbs, sep, fcr, reb = (np.full(shape, np.nan) for _ in range(5))
    shapes = None
    xl = None
    for i, k in enumerate(ks):
        c = fem.contact(float(k))
        for j, on in enumerate((True, False)):
            o = c.operating_points(cone_field=on)
            dns[i, j] = o.d_ns.from_end_um if o.d_ns.kind == "interior" else np.nan
            desbs[i, j] = o.d_esbs.from_end_um if o.d_esbs.kind == "interior" else np.nan
            sep[i, j] = o.separation_um
            fcr[i, j] = o.resonance.frequency
            reb[i, j] = o.rebound
        z = np.abs(c.solve([fcr[i, 0]]).z.values[0])
        if shapes is None:
            xl = c.x_over_l
            shapes = np.full((ks.size, xl.size), np.nan)
        shapes[i] = z / z.max()
    j_match = int(np.argmin(np.abs(np.log(ks / match_k_star))))  # the swept k* nearest to match_k_star
    cones = [float(k_cone), rebound_matched_cone(probe, reb[j_match, 0], float(ks[j_match]))["k_cone_n_per_m"] or np.nan]
    beam = {q: np.full((ks.size, 2), np.nan) for q in ("d_ns", "d_esbs", "sep", "fcr", "reb")}
    for i, k in enumerate(ks):
        for j, kc in enumerate(cones):
            if not np.isfinite(kc):
                continue
            b = operating_points(probe, Contact.isotropic(float(k), tip_model="cone-full", cone_lateral_stiffness=kc), "m4")
            beam["d_ns"][i, j] = b.d_ns.from_end_um if b.d_ns.kind == "interior" else np.nan
            beam["d_esbs"][i, j] = b.d_esbs.from_end_um if b.d_esbs.kind == "interior" else np.nan
            beam["sep"][i, j] = b.separation_um
            beam["fcr"][i, j] = b.resonance.frequency
            beam["reb"][i, j] = b.rebound
    dims, bdims = ("k_star", "cone_field"), ("k_star", "beam_k_cone")
    um = {"units": "um"}
    g = fem.geometry
    attrs = {"probe": probe.name, "mesh": str(mesh), "beam_model": "m4", "beam_k_cone_paper_n_per_m": float(k_cone),
             "beam_k_cone_matched_n_per_m": float(cones[1]), "beam_k_cone_matched_at_k_star": float(ks[j_match]),
             "n_elements": fem.m3d.n_elements, "electrostatic_dofs": fem.field.n_dofs}
    for key, v in g.as_dict().items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            attrs[f"geometry_{key}"] = float(v)
    return xr.Dataset(
        {"d_ns_from_end_um": (dims, dns, um), "d_esbs_from_end_um": (dims, desbs, um),
         "separation_um": (dims, sep, {"units": "um", "long_name": "D-NS − D-ESBS (NaN unless both interior)"}),
         "f_cr_hz": (dims, fcr, {"units": "Hz"}), "rebound": (dims, reb, {"units": "1", "long_name": "|z(L)| / max|z| at f_CR"}),
         "mode_shape": (("k_star", "x_over_l"), shapes, {"units": "1", "long_name": "|z| / max|z| at f_CR (3-D)"}),
         "beam_d_ns_from_end_um": (bdims, beam["d_ns"], um), "beam_d_esbs_from_end_um": (bdims, beam["d_esbs"], um),
         "beam_separation_um": (bdims, beam["sep"], um), "beam_f_cr_hz": (bdims, beam["fcr"], {"units": "Hz"}),
         "beam_rebound": (bdims, beam["reb"], {"units": "1"})},
        coords={"k_star": ("k_star", ks, {"units": "N/m"}),
                "cone_field": ("cone_field", [1, 0], {"units": "1", "long_name": "cone's electrostatic traction on (1) / off (0)"}),
                "x_over_l": ("x_over_l", xl, {"units": "1"}),
                "beam_k_cone": ("beam_k_cone", ["paper", "rebound-matched"]),
                "beam_k_cone_n_per_m": ("beam_k_cone", np.asarray(cones, float), {"units": "N/m"})},
        attrs=attrs,
    )


#: Young's modulus that makes the 3-D tip rigid for the limit (d) (×1000 silicon), Pa.
RIGID_TIP_YOUNG = 170e12


def f_cr_limits(probe: Probe | None = None, k_stars=(1e4, 1e5, 1e6), mesh: str | float = "default",
                k_cone: float = 2e3) -> list[dict]:
    """Comparison (d): the 3-D f_CR against the beam's in limits that isolate lever, tip and contact."""
    probe = preset("multi75e-g") if probe is None else probe
    geo = ProbeGeometry.from_probe(probe)
    beam_probe = probe.replace(tip_height=probe.tip_height + geo.thickness / 2)  # apex below the beam axis
    cases = [
        ("frictionless", {}, lambda k: ContactSprings(0.0, 0.0, k),
         beam_probe, lambda k: Contact(normal_stiffness=k, lateral_stiffness=0.0), "m3"),
        ("frictionless, nu=0", {"material": Material(poisson=0.0)}, lambda k: ContactSprings(0.0, 0.0, k),
         beam_probe, lambda k: Contact(normal_stiffness=k, lateral_stiffness=0.0), "m3"),
        ("rigid tip", {"tip_material": Material(young=RIGID_TIP_YOUNG)}, lambda k: ContactSprings.isotropic(k),
         beam_probe, lambda k: Contact.isotropic(k), "m3"),
        ("as built", {}, lambda k: ContactSprings.isotropic(k),
         probe, lambda k: Contact.isotropic(k, tip_model="cone-full", cone_lateral_stiffness=k_cone), "m4"),
    ]
    rows = []
    for name, mk, springs, bprobe, contact, bmodel in cases:
        fem = FEMModel(probe, mesh=mesh, **mk)
        if name.startswith("frictionless"):  # the free lever (the beam's f_free is the probe's)
            f0 = float(fem.contact(ContactSprings(0, 0, 0, 0, 0, 0)).ritz.eigenfrequencies_hz[0])
            rows.append({"case": f"free{name[len('frictionless'):]}", "k_star": 0.0, "f_cr_fem_hz": f0,
                         "f_cr_beam_hz": probe.free_resonance_hz, "beam_model": "m3",
                         "f_cr_rel": f0 / probe.free_resonance_hz - 1.0, "mesh": str(mesh), "n_elements": fem.m3d.n_elements})
        for k in k_stars:
            f3 = fem.contact(springs(float(k))).resonance().frequency
            fb = operating_points(bprobe, contact(float(k)), bmodel).resonance.frequency
            rows.append({"case": name, "k_star": float(k), "f_cr_fem_hz": f3, "f_cr_beam_hz": fb, "beam_model": bmodel,
                         "f_cr_rel": f3 / fb - 1.0, "mesh": str(mesh), "n_elements": fem.m3d.n_elements})
    return rows
