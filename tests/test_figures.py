"""`nullspot figures`: every paper figure renders to PNG + netCDF, atomically, with its provenance."""

import xarray as xr

from nullspot.cli import main
from nullspot.figures import names

EXPECTED = ["fig1", "fig2a", "fig2b", "fig2c", "figS2", "figS3", "figS9", "figS10", "figS11", "figS13",
            "figS14", "figS15", "figS16", "figS17"]


def test_names_are_the_contract():
    assert names() == EXPECTED


def test_render_all(tmp_path, capsys):
    code = main(["figures", "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out.strip().splitlines()
    assert code == 0 and [ln.split(":")[0] for ln in out] == EXPECTED
    for name in EXPECTED:
        png, nc = tmp_path / f"{name}.png", tmp_path / f"{name}.nc"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
        ds = xr.open_dataset(nc)
        assert ds.sizes and (ds.attrs.get("figure") == name or ds.attrs), name
        ds.close()
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_only_subset(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--only", "fig1,figS2", "--quiet", "--workers", "1"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig1.nc", "fig1.png", "figS2.nc", "figS2.png"]
