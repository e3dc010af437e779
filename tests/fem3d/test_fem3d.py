"""3-D FE model (issue #6): geometry, field, mechanics, observables, comparisons, CLI (coarse meshes)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("ngsolve", reason="the fem3d extra is not installed: pip install 'nullspot[fem3d]'")

import nullspot as ns  # noqa: E402
from nullspot.errors import NullspotError  # noqa: E402
from nullspot.fem3d import (AGREEMENT_TOLERANCE, FEMError, FEMModel, ProbeGeometry, beam_agreement,  # noqa: E402
                            build_mesh, calibrate_cone_to_fem, lever_thickness)
from nullspot.fem3d.electrostatics import solve_field  # noqa: E402
from nullspot.errors import ParameterError  # noqa: E402
from nullspot.fem3d.mechanics import ContactSprings, Material, direct_response  # noqa: E402


@pytest.fixture(scope="module")
def probe():
    return ns.preset("multi75e-g")


@pytest.fixture(scope="module")
def coarse(probe):
    return FEMModel(probe, mesh="coarse")


@pytest.fixture(scope="module")
def contact_1e5(coarse):
    return coarse.contact(1e5)


def test_thickness_from_k_e_w(probe):
    t = lever_thickness(probe)
    assert 170e9 * probe.width * t**3 / (4 * probe.length**3) == pytest.approx(probe.spring_constant, rel=1e-12)
    assert t == pytest.approx(2.99e-6, rel=1e-2)


def test_mesh_boundaries_and_patch(probe):
    m = build_mesh(ProbeGeometry.from_probe(probe), "coarse")
    names = set(m.mesh.GetBoundaries())
    assert {"clamp", "lever", "cone", "apex", "sample", "sym"} <= names
    assert set(m.mesh.GetMaterials()) == {"probe", "air"}
    from ngsolve import BND, Integrate

    area = Integrate(1, m.mesh, BND, definedon=m.mesh.Boundaries("apex"))
    assert area == pytest.approx(m.apex_area_um2, rel=1e-6)
    assert m.n_probe_elements > 0 and m.n_elements > m.n_probe_elements


def test_bad_geometry_is_a_nullspot_error(probe):
    with pytest.raises(NullspotError):
        ProbeGeometry.from_probe(probe, tip_half_angle=math.radians(80))
    with pytest.raises(NullspotError):
        FEMModel(probe, mesh="ultra")


def test_traction_total_equals_capacitance_derivative(probe):
    """Σ of the split Maxwell-stress loads = dC/ds (the energy method) along the sample normal."""
    caps = {}
    for gap in (0.25e-6, 0.35e-6):
        m = build_mesh(ProbeGeometry.from_probe(probe, apex_gap=gap), "default")
        caps[gap] = solve_field(m, 3).capacitance_f
    dcds = (caps[0.25e-6] - caps[0.35e-6]) / 0.1e-6  # N per V² (first harmonic per V_AC·ΔV)
    model = FEMModel(probe, mesh="default", field_order=3)
    model.contact(1e4)  # assembling the loads fills the part forces
    f = sum(model.field.forces_n.values())
    fn = -float(np.dot(f, model.geometry.sample_normal))
    assert fn == pytest.approx(dcds, rel=0.05)
    shares = model.field.normal_shares()
    assert sum(shares.values()) == pytest.approx(1.0)
    assert all(0 < v < 1 for v in shares.values())


def test_ritz_model_matches_direct_solve(contact_1e5):
    c = contact_1e5
    f = 0.9 * c.resonance().frequency
    w = 2 * np.pi * f
    d_um = 1e-6
    load = d_um * c.system.loads["piezo_k"]
    load_c = d_um * c.system.loads["piezo_c"]
    u = direct_response(c.system, w, load, load_c)
    q = c.reduced([f], ns.Drive.piezo(1e-12))[0]
    u_r = c.ritz.V @ q
    assert np.linalg.norm(u_r - u) / np.linalg.norm(u) < 1e-4  # Ritz truncation, measured ~1e-5


def test_dataset_layout_like_beam(contact_1e5, probe):
    ds = contact_1e5.solve([30e3, 400e3])
    assert ds.z.dims == ("frequency", "x") and ds.dz_dx.dims == ("frequency", "x")
    assert np.iscomplexobj(ds.z.values)
    assert ds.x.attrs["units"] == "m" and float(ds.x.max()) == pytest.approx(probe.length)
    assert np.allclose(ds.x_over_l.values, ds.x.values / probe.length)
    assert ds.attrs["model"] == "fem3d" and ds.attrs["n_dofs"] > 0 and ds.attrs["mesh"] == "coarse"
    # the slope is the derivative of the displacement along the line
    z = ds.z.values[0]
    dz = np.gradient(z, ds.x.values)
    s = ds.dz_dx.values[0]
    mid = slice(100, 1000)
    assert np.max(np.abs(dz[mid] - s[mid])) < 2e-2 * np.max(np.abs(s))


def test_operating_points_and_cone_switch(contact_1e5):
    on = contact_1e5.operating_points(cone_field=True)
    off = contact_1e5.operating_points(cone_field=False)
    for o in (on, off):
        assert o.d_ns.kind == "interior" and 0.8 < o.d_ns.x_over_l < 1.0
        assert o.s_ns.kind == "interior" and 0.05 < o.s_ns.x_over_l < 0.9
        assert 0 < o.rebound < 1
        assert o.resonance.frequency > 300e3
    # the NS is mechanical (same with the cone field off); the ESBS moves
    assert on.d_ns.x_over_l == off.d_ns.x_over_l
    assert on.d_esbs.x_over_l != pytest.approx(off.d_esbs.x_over_l, abs=1e-4)
    d = on.to_dict()
    for key in ("f_cr_hz", "d_ns", "s_ns", "d_esbs", "s_esbs", "rebound", "n_dofs"):
        assert key in d
    assert set(d["d_ns"]) == {"x_over_l", "from_end_um", "depth", "kind"}


def test_piezo_nulls_are_searched_once_per_contact(coarse, monkeypatch):
    """The D-NS/S-NS search (piezo drive at f_CR) does not depend on the cone field: a contact
    searches it once, and what it then reuses is what a new search finds."""
    from nullspot.fem3d import model as fem_model

    calls = []
    real = fem_model.find_null
    monkeypatch.setattr(fem_model, "find_null", lambda *a, **k: calls.append(1) or real(*a, **k))
    c = coarse.contact(1e5)
    on, off = c.operating_points(cone_field=True), c.operating_points(cone_field=False)
    assert len(calls) == 4 + 2  # the four points, then only the two ESBS with the cone field off
    assert off.d_ns == on.d_ns and off.s_ns == on.s_ns and off.rebound == on.rebound
    c._piezo = None  # search again from scratch: the same nulls
    again = c.operating_points(cone_field=False)
    assert again.d_ns == on.d_ns and again.s_ns == on.s_ns and again.d_esbs == off.d_esbs


def test_beam_agreement_two_levels():
    """(a) slender lever, short stiff tip, ν = 0: within the stated tolerance; errors shrink."""
    res = {lvl: beam_agreement(k_stars=(100.0, 1000.0), mesh=lvl) for lvl in ("coarse", "default")}
    for lvl, r in res.items():
        tol = AGREEMENT_TOLERANCE[lvl]
        for key, v in r["worst"].items():
            assert v <= tol[key], (lvl, key, v, tol[key])
    assert AGREEMENT_TOLERANCE["default"]["f_free_rel"] < AGREEMENT_TOLERANCE["coarse"]["f_free_rel"]
    assert res["default"]["worst"]["f_free_rel"] < res["coarse"]["worst"]["f_free_rel"]
    assert res["default"]["worst"]["shape"] < res["coarse"]["worst"]["shape"]


def test_calibrated_cone_reproduces_fem_rebound(probe, coarse):
    r = calibrate_cone_to_fem(probe, 1e5, model=coarse)
    assert r["rebound_beam"] == pytest.approx(r["rebound_fem"], abs=1e-4)
    assert 10 < r["k_cone_n_per_m"] < 1e7


def test_free_contact_has_no_resonance(coarse):
    c = coarse.contact(ContactSprings(0, 0, 0, 0, 0, 0))
    assert c.ritz.eigenfrequencies_hz[0] == pytest.approx(75e3, rel=0.05)
    with pytest.raises(FEMError):
        c.resonance()


def test_cli_json(tmp_path):
    import typer
    from typer.testing import CliRunner

    from nullspot.fem3d.cli import register

    app = typer.Typer()
    register(app)

    @app.callback()
    def _root():  # pragma: no cover - typer needs a callback for a one-command group
        pass

    out = CliRunner().invoke(app, ["fem3d", "--kstar", "1e4", "--mesh", "coarse", "--json"])
    assert out.exit_code == 0, out.output
    d = json.loads(out.output)
    for key in ("f_cr_hz", "d_ns", "s_ns", "d_esbs", "s_esbs", "rebound", "n_dofs", "seconds", "peak_memory_mb"):
        assert key in d
    assert d["mesh"] == "coarse" and d["n_dofs"] > 0
    # issue #12: the rebound-matched beam cone and the separation with the cone's field on and off
    assert d["separation_cone_field_on_um"] == d["separation_um"]
    for key in ("separation_cone_field_off_um", "k_cone_n_per_m", "k2_scalar_n_per_m"):
        assert key in d
    from nullspot.studies.calibration import calibrate_cone

    cal = calibrate_cone(ns.preset("multi75e-g"), d["rebound"], 1e4, "kcone")
    assert d["k_cone_n_per_m"] == pytest.approx(cal["value_n_per_m"], rel=1e-9)
    out2 = CliRunner().invoke(app, ["fem3d", "--kstar", "1e4", "--mesh", "coarse", "--no-cone-field"])
    assert out2.exit_code == 0 and "cone field off" in out2.output


def test_example_runs():
    import runpy
    from pathlib import Path

    p = Path(__file__).resolve().parents[2] / "examples" / "fem3d_operating_points.py"
    runpy.run_path(str(p), run_name="__main__")


def _write_probe_stl(path, probe, t):
    """A closed lever + square pyramid surface (µm, nullspot.sem.mesh convention), 22 triangles."""
    L, w, H, xc = probe.length * 1e6, probe.width * 1e6, probe.tip_height * 1e6, probe.contact_position * 1e6
    b = H * math.tan(math.radians(20))

    def P(*v):
        return np.array(v, float)

    tris = []

    def quad(p0, p1, p2, p3):
        tris.extend([(p0, p1, p2), (p0, p2, p3)])

    quad(P(0, -w / 2, t), P(L, -w / 2, t), P(L, w / 2, t), P(0, w / 2, t))
    quad(P(0, -w / 2, 0), P(L, -w / 2, 0), P(L, -w / 2, t), P(0, -w / 2, t))
    quad(P(0, w / 2, 0), P(0, w / 2, t), P(L, w / 2, t), P(L, w / 2, 0))
    quad(P(0, -w / 2, 0), P(0, -w / 2, t), P(0, w / 2, t), P(0, w / 2, 0))
    quad(P(L, -w / 2, 0), P(L, w / 2, 0), P(L, w / 2, t), P(L, -w / 2, t))
    for x0, x1, y0, y1 in ((0, xc - b, -w / 2, w / 2), (xc + b, L, -w / 2, w / 2), (xc - b, xc + b, -w / 2, -b),
                           (xc - b, xc + b, b, w / 2)):
        quad(P(x0, y0, 0), P(x0, y1, 0), P(x1, y1, 0), P(x1, y0, 0))
    base = [P(xc - b, -b, 0), P(xc + b, -b, 0), P(xc + b, b, 0), P(xc - b, b, 0)]
    for i in range(4):
        tris.append((base[i], base[(i + 1) % 4], P(xc, 0, -H)))
    with open(path, "w") as f:
        f.write("solid probe\n")
        for tr in tris:
            f.write(" facet normal 0 0 0\n  outer loop\n" + "".join(f"   vertex {v[0]} {v[1]} {v[2]}\n" for v in tr)
                    + "  endloop\n endfacet\n")
        f.write("endsolid probe\n")


def test_stl_import_matches_parametric_geometry(tmp_path, probe):
    """An STL of the same lever + pyramid gives the parametric model's D-NS/D-ESBS (full model)."""
    stl = tmp_path / "probe.stl"
    _write_probe_stl(stl, probe, lever_thickness(probe) * 1e6)
    a = FEMModel(probe, geometry=ProbeGeometry.from_stl(stl, probe), mesh="default").contact(1e5).operating_points()
    b = FEMModel(probe, geometry=ProbeGeometry.from_probe(probe, symmetric=False), mesh="default").contact(1e5) \
        .operating_points()
    assert a.resonance.frequency == pytest.approx(b.resonance.frequency, rel=1e-2)
    assert a.d_ns.from_end_um == pytest.approx(b.d_ns.from_end_um, abs=0.1)
    assert a.d_esbs.from_end_um == pytest.approx(b.d_esbs.from_end_um, abs=0.2)


def test_bad_material_is_a_parameter_error():
    for kw in (dict(young=-1.0), dict(poisson=0.6), dict(density=0.0)):
        with pytest.raises(ParameterError):
            Material(**kw)
    with pytest.raises(ParameterError):
        ContactSprings(-1.0, 0.0, 0.0)
    with pytest.raises(ParameterError):
        ProbeGeometry.from_probe(ns.preset("multi75e-g"), tip_axis_tilt=math.radians(25))  # beyond α = 20°


@pytest.mark.parametrize("kw", [dict(tip_axis_tilt=math.radians(11)), dict(tip_wall=1e-6), dict(tip_shape="cone"),
                                dict(tip_wall=1e-6, tip_axis_tilt=math.radians(11), split_tip=True)],
                         ids=["rotated", "hollow", "cone", "split-rotated-hollow"])
def test_tip_variants_mesh_to_their_volume(probe, kw):
    from ngsolve import Integrate

    g = ProbeGeometry.from_probe(probe, **kw)
    m = build_mesh(g, "coarse")
    vol = Integrate(1.0, m.mesh, definedon=m.mesh.Materials("probe")) * m.mirror_factor * 1e-18
    tol = 2e-3 if g.tip_shape == "pyramid" else 2e-2 * g.tip_volume() / (g.lever_volume() + g.tip_volume()) + 2e-3
    assert vol == pytest.approx(g.lever_volume() + g.tip_volume(), rel=tol)
    assert ("tipbase" in set(m.mesh.GetBoundaries())) == g.split_tip


def test_rigid_tip_and_soft_tip_move_rebound_and_f_cr_oppositely(probe, contact_1e5):
    """A stiffer tip locks the apex (lower rebound, higher f_CR); a softer one releases it."""
    base = contact_1e5.operating_points()
    out = {}
    for name, young in (("rigid", 170e12), ("soft", 50e9)):
        m = FEMModel(probe, mesh="coarse", tip_material=Material(young=young))
        out[name] = m.contact(1e5).operating_points()
    assert out["rigid"].rebound < base.rebound < out["soft"].rebound
    assert out["rigid"].resonance.frequency > base.resonance.frequency > out["soft"].resonance.frequency


def test_f_cr_limits_frictionless_lever_is_the_beam(probe):
    """Without lateral springs the 3-D lever is the beam's (m3, k2 = 0) to the plate/shear effect,
    here ≤ 5 % on the coarse mesh (docs/fem3d.md: ≤ 2 % on the default mesh)."""
    from nullspot.fem3d.compare import f_cr_limits

    rows = {r["case"]: r for r in f_cr_limits(probe, k_stars=(1e5,), mesh="coarse") if r["k_star"] > 0}
    assert abs(rows["frictionless, nu=0"]["f_cr_rel"]) < 0.05
    assert rows["as built"]["f_cr_rel"] > rows["frictionless, nu=0"]["f_cr_rel"]


def test_separation_dataset_is_labelled(probe, coarse):
    from nullspot.fem3d.compare import separation_vs_kstar

    ds = separation_vs_kstar(probe, (1e4, 1e5), model=coarse)
    for name in list(ds.data_vars) + [c for c in ds.coords if ds[c].dtype.kind in "fi"]:
        assert "units" in ds[name].attrs, name
    assert ds.beam_k_cone.values.tolist() == ["paper", "rebound-matched"]
    assert np.all(np.isnan(ds.d_esbs_from_end_um.values) | (ds.d_esbs_from_end_um.values > 0))  # no 0 µm points
    assert ds.mode_shape.max() == pytest.approx(1.0)
    # the matched cone reproduces the 3-D rebound at the matching k*
    j = int(np.argmin(np.abs(ds.k_star.values - 1e5)))
    assert float(ds.beam_rebound.values[j, 1]) == pytest.approx(float(ds.rebound.values[j, 0]), abs=1e-3)


def test_parameter_sweep_caches(tmp_path, probe):
    from nullspot.fem3d.sensitivity import parameter_sweep, sensitivities

    a = parameter_sweep("tip_young_gpa", [150.0, 170.0, 190.0], (1e5,), mesh="coarse", cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.nc"))) == 3
    b = parameter_sweep("tip_young_gpa", [150.0, 170.0, 190.0], (1e5,), mesh="coarse", cache_dir=tmp_path)
    assert np.array_equal(a.f_cr_hz.values, b.f_cr_hz.values)
    sl = sensitivities(a)
    assert sl["f_cr_hz"]["slope"][0] > 0 and sl["rebound"]["slope"][0] < 0  # stiffer tip: higher f_CR, less rebound
    assert a.rebound.attrs["units"] == "1" and a.tip_young_gpa.attrs["units"] == "GPa"
