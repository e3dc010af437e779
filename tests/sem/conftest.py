import pytest

pytest.importorskip("skimage")
pytest.importorskip("tifffile")
pytest.importorskip("trimesh")
