import json

import pytest
import typer
from typer.testing import CliRunner

import nullspot as ns
from nullspot import sem
from nullspot.errors import NullspotError
from nullspot.sem.cli import register


@pytest.fixture(scope="module")
def app():
    a = typer.Typer()

    @a.callback()
    def _cb():  # so that subcommand names work
        pass

    register(a)
    return a


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    d = tmp_path_factory.mktemp("sem")
    g = sem.LeverGeometry()
    top = sem.render_top_view(g, rotation_deg=2.5, streaks=6, seed=1).save(d / "top.tif")
    side = sem.render_side_view(g, rotation_deg=-1.5, streaks=3, seed=2).save(d / "side.tif", flavor="fei")
    back = sem.render_top_view(g, tip_visible=False, seed=4).save(d / "back.tif", flavor="none")
    return d, top, side, back


def test_sem_measure_json_probe_png_stl(app, images):
    d, top, side, _ = images
    out, png, stl = d / "p.toml", d / "ov.png", d / "p.stl"
    r = CliRunner().invoke(app, ["sem-measure", str(top), "--side", str(side), "--json", "--png", str(png),
                                 "--out", str(out), "--stl", str(stl)])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert abs(doc["length_um"] - 225.0) < 0.6 and doc["length_err_um"] > 0
    assert abs(doc["tip_height_um"] - 12.0) < 0.35
    assert "not measurable by SEM" in doc["sources"]["spring_constant"]
    probe = ns.load_probe(out)
    assert abs(probe.length * 1e6 - doc["length_um"]) < 1e-5 and probe.spring_constant == 2.8
    assert png.stat().st_size > 10_000
    assert doc["stl"]["watertight"] and stl.exists()


def test_sem_measure_text_and_warnings(app, images):
    d, _, _, back = images
    r = CliRunner().invoke(app, ["sem-measure", str(back), "--scale-um-per-px", "0.3", "--tilt-deg", "10"])
    assert r.exit_code == 0, r.output
    assert "length L" in r.stdout and "base probe multi75e-g" in r.stdout
    assert "warning: " in r.stderr and "no tip visible" in r.stderr
    assert ns.load_probe(back.with_suffix(".probe.toml")).tilt == pytest.approx(0.174532925, rel=1e-6)


def test_sem_measure_no_scale_raises_nullspot_error(app, images):
    d, _, _, back = images
    r = CliRunner().invoke(app, ["sem-measure", str(back)])
    assert r.exit_code != 0
    assert isinstance(r.exception, NullspotError) and "scale" in str(r.exception)


def _main(argv, capsys):
    from nullspot.cli import main

    code = main(argv)
    return code, capsys.readouterr()


def test_failed_measurement_writes_no_probe_file(images, capsys, tmp_path):
    """A view that cannot be measured: exit ≠ 0, one `error:` line, and no probe file (nor STL, PNG)."""
    noisy = sem.render_top_view(sem.LeverGeometry(), electrons_per_px=0.2, seed=5, streaks=4).save(tmp_path / "n.tif")
    out, png = tmp_path / "n.toml", tmp_path / "n.png"
    code, cap = _main(["sem-measure", str(noisy), "--out", str(out), "--png", str(png)], capsys)
    assert code != 0
    lines = [ln for ln in cap.err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, cap.err
    assert not out.exists() and not png.exists()
    assert not list(tmp_path.glob(".*partial*"))


def test_stl_without_side_view_fails_before_writing(images, capsys, tmp_path):
    d, top, _, _ = images
    out, stl = tmp_path / "p.toml", tmp_path / "p.stl"
    code, cap = _main(["sem-measure", str(top), "--out", str(out), "--stl", str(stl)], capsys)
    assert code != 0 and "error:" in cap.err and "thickness" in cap.err
    assert not out.exists() and not stl.exists()
