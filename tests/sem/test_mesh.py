"""Three silhouettes → closed STL surface: closed, consistently oriented, right volume and size."""

import pytest

from nullspot import sem

SHAPES = [
    sem.LeverShape(225, 28, 3, 12, 10.9, 20, end_taper=8, end_width=12),
    sem.LeverShape(200, 35, 2.5, 15, 14, 15),
    sem.LeverShape(125, 30, 4, 10, 5, 25, end_taper=14, end_width=0.0, tip_axis_tilt_deg=5.0),
]


@pytest.mark.parametrize("shape", SHAPES, ids=["trapezoid", "rectangle", "triangle-tilted-tip"])
def test_surface_is_closed_and_matches_geometry(shape, tmp_path):
    import trimesh

    voxel = 0.4
    mesh = sem.surface_mesh(shape, voxel_um=voxel)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    if shape.tip_axis_tilt_deg == 0:
        assert mesh.volume == pytest.approx(shape.analytic_volume(), rel=0.025)
    lo, hi = mesh.bounds
    tol = voxel  # one voxel (the tip apex is a point, rounded by one cell)
    assert lo[0] == pytest.approx(0.0, abs=tol) and hi[0] == pytest.approx(shape.length, abs=tol)
    assert lo[1] == pytest.approx(-shape.width / 2, abs=tol) and hi[1] == pytest.approx(shape.width / 2, abs=tol)
    assert hi[2] == pytest.approx(shape.thickness, abs=tol)
    assert lo[2] == pytest.approx(-shape.tip_height, abs=2 * tol)
    p = sem.write_stl(mesh, tmp_path / "probe.stl")
    back = trimesh.load(p)
    assert back.is_watertight and back.volume == pytest.approx(mesh.volume, rel=1e-6)


def test_mesh_from_measured_geometry_needs_thickness():
    g = sem.LeverGeometry()
    top = sem.measure_top_view(sem.from_array(sem.render_top_view(g, seed=1).data, 0.3))
    with pytest.warns(sem.SEMWarning):
        geom = sem.combine(top)
    with pytest.raises(sem.SEMError, match="thickness"):
        sem.shape_from_geometry(geom)
    side = sem.measure_side_view(sem.from_array(sem.render_side_view(g, seed=2).data, 0.1))
    shape = sem.shape_from_geometry(sem.combine(top, side))
    mesh = sem.surface_mesh(shape, voxel_um=0.5)
    truth = sem.LeverShape(225, 28, 3, 12, 10.9, 20, end_taper=8, end_width=12)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(truth.analytic_volume(), rel=0.06)  # t from the side view ±0.1 µm
