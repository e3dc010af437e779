import numpy as np
import pytest

from nullspot import sem


@pytest.mark.parametrize("flavor,source", [("zeiss", "CZ_SEM"), ("fei", "FEI"), ("resolution", "TIFF resolution")])
def test_scale_from_tiff_tags(tmp_path, flavor, source):
    data = (np.random.default_rng(0).random((40, 60)) * 255).astype(np.uint8)
    p = sem.write_tiff(tmp_path / "a.tif", data, 0.2468, flavor)
    im = sem.load_image(p)
    assert im.scale_source == source
    assert abs(im.scale_um_per_px - 0.2468) < 1e-6


def test_user_scale_wins_and_warns_on_mismatch(tmp_path):
    data = (np.random.default_rng(0).random((40, 60)) * 255).astype(np.uint8)
    p = sem.write_tiff(tmp_path / "a.tif", data, 0.25, "zeiss")
    with pytest.warns(sem.SEMWarning, match="differs from the CZ_SEM metadata"):
        im = sem.load_image(p, scale_um_per_px=0.3)
    assert im.scale_um_per_px == 0.3 and im.scale_source == "user"


def test_bad_inputs(tmp_path):
    with pytest.raises(sem.SEMError, match="does not exist"):
        sem.load_image(tmp_path / "missing.tif")
    with pytest.raises(sem.ScaleError, match="outside the valid range"):
        sem.from_array(np.eye(5), -1.0)
    (tmp_path / "junk.tif").write_bytes(b"not an image")
    with pytest.raises(sem.SEMError, match="cannot read image"):
        sem.load_image(tmp_path / "junk.tif")
