"""The three CLI commands, registered on a local Typer app (JSON contracts of issue #4)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from nullspot.errors import NullspotError
from nullspot.experiment.cli import register



@pytest.fixture(scope="module")
def app():
    a = typer.Typer()
    register(a)
    return a


def _json(app, args):
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, (r.output, r.exception)
    return json.loads(r.stdout)  # warnings go to stderr


def test_analyze_sweep_json_contract(app, sweep, tmp_path):
    pytest.importorskip("matplotlib")
    png, nc = tmp_path / "s.png", tmp_path / "s.nc"
    d = _json(app, ["analyze-sweep", str(sweep.paths[0].parent), "--log", str(sweep.log), "--json",
                    "--png", str(png), "--out", str(nc)])
    for k in ("positions_um", "resonance_hz", "antiresonance_hz", "d_ns_um", "d_ns_ci_um",
              "d_ns_inside_span", "n_positions", "skipped"):
        assert k in d
    assert d["n_positions"] == 30 and len(d["resonance_hz"]) == 30 and d["skipped"] == []
    assert d["d_ns_ci_um"][0] <= sweep.d_ns_um <= d["d_ns_ci_um"][1] and d["d_ns_inside_span"] is True
    assert png.stat().st_size > 10_000
    import xarray as xr

    with xr.open_dataset(nc) as ds:
        assert ds.sizes["position"] == 30 and ds.attrs["d_ns_um"] == pytest.approx(d["d_ns_um"])


def test_analyze_sweep_reports_skipped_and_nulls(app, tmp_path):
    from nullspot.experiment.synthetic import synthetic_sweep

    sw = synthetic_sweep(tmp_path, positions_um=np.arange(0.0, 30.0, 3.0), n_freq=300, seed=4)
    sw.paths[3].write_text("IGOR\nWAVES\tFrequency\tAmp\nBEGIN\n\t1\t2\n")  # no END
    d = _json(app, ["analyze-sweep", *map(str, sw.paths), "--log", str(sw.log), "--json"])
    assert d["n_positions"] == 9 and len(d["skipped"]) == 1
    assert "missing END" in d["skipped"][0]["reason"] and sw.paths[3].name in d["skipped"][0]["file"]
    assert all(v is None or isinstance(v, float) for v in d["antiresonance_hz"])


def test_cli_errors_are_nullspot_errors(app, tmp_path):
    bad = tmp_path / "Tune_bad_X0_0000.txt"
    bad.write_text("not igor")
    with pytest.raises(NullspotError, match="no readable tune"):
        app(args=["analyze-sweep", str(bad), "--json"], standalone_mode=False)
    with pytest.raises(NullspotError, match="no such file"):
        app(args=["analyze-contrast", str(tmp_path / "missing.ibw")], standalone_mode=False)


def test_analyze_contrast_json_contract(app, images, tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "c.png"
    d = _json(app, ["analyze-contrast", *map(str, images.paths), "--json", "--png", str(png)])
    e = d["d_esbs_um"]
    for k in ("trace", "retrace", "average"):
        assert abs(e[k] - images.d_esbs_um[k]) < 0.4 and len(e[f"{k}_ci_um"]) == 2
    assert d["gradient_pm_per_um"] < 0 and abs(d["gradient_pct_per_um"]) > 0.5
    assert png.stat().st_size > 10_000
    pos = ",".join(str(p + 100) for p in images.positions_um)
    d2 = _json(app, ["analyze-contrast", *map(str, images.paths), "--positions", pos, "--json"])
    assert d2["d_esbs_um"]["average"] == pytest.approx(e["average"] + 100, abs=1e-6)


def test_analyze_load_json(app, tmp_path):
    from nullspot.experiment.synthetic import default_contact, synthetic_sweep

    for load, k in ((250, 3e3), (750, 1e4), (1250, 3e4)):
        synthetic_sweep(tmp_path / f"run_{load}nN", contact=default_contact(k), load_nn=load,
                        positions_um=np.arange(0.0, 30.0, 3.0), n_freq=300, seed=load)
    d = _json(app, ["analyze-load", str(tmp_path), "--json"])
    assert d["loads_nN"] == [250, 750, 1250] and all(x is not None for x in d["d_ns_um"])
    assert d["f_cr_hz"] == sorted(d["f_cr_hz"]) and "saturation" in d


def test_real_folder_cli(app, real_dir, tmp_path):
    pytest.importorskip("matplotlib")
    d = _json(app, ["analyze-sweep", str(real_dir), "--json", "--png", str(tmp_path / "r.png")])
    assert d["positions_um"] == [0.0, 10.0, 25.0] and d["n_positions"] == 3 and d["skipped"] == []
    assert 10 < d["d_ns_um"] < 25 and d["d_ns_inside_span"]

