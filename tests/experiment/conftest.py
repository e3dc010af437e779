"""Shared fixtures: synthetic sweeps and images from the solver, the real sample folder."""

from __future__ import annotations

from pathlib import Path

import pytest

REAL = Path(__file__).resolve().parents[3] / "shared" / "data" / "laser_sweep_1000nN"
if not REAL.is_dir():  # the work tree may live elsewhere; the sample sits in ../shared
    REAL = Path("/work/shared/data/laser_sweep_1000nN")


@pytest.fixture(scope="session")
def real_dir() -> Path:
    if not REAL.is_dir():
        pytest.skip("real sample folder ../shared/data/laser_sweep_1000nN is absent")
    return REAL


@pytest.fixture(scope="session")
def sweep(tmp_path_factory):
    from nullspot.experiment.synthetic import synthetic_sweep

    return synthetic_sweep(tmp_path_factory.mktemp("sweep"), noise=0.03, seed=1)


@pytest.fixture(scope="session")
def images(tmp_path_factory):
    pytest.importorskip("igorwriter")
    pytest.importorskip("igor2")
    from nullspot.experiment.synthetic import synthetic_images

    return synthetic_images(tmp_path_factory.mktemp("images"), seed=1)
