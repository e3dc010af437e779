"""Package layout: every public name resolves from ``nullspot.experiment``, importing the CLI
module stays light, and one file-collection helper treats tunes and images alike."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import nullspot.experiment as experiment
from nullspot.experiment import io
from nullspot.experiment.errors import DataFormatError, DataWarning


def test_every_public_name_resolves():
    """Also after the submodules are imported: ``spectrogram`` and ``domain_means`` are both a
    module and the function the package re-exports, and the package must keep the function."""
    import importlib
    import types

    for mod in ("spectrogram", "domain_means", "branches", "pipeline", "load", "desbs"):
        importlib.import_module(f"nullspot.experiment.{mod}")
    for name in experiment.__all__:
        value = getattr(experiment, name)
        assert value is not None and not isinstance(value, types.ModuleType), name
    with pytest.raises(AttributeError):
        experiment.no_such_name  # noqa: B018


def test_cli_import_loads_no_analysis_module():
    code = ("import sys, nullspot.experiment.cli; "
            "print(sorted(m for m in sys.modules if m.startswith('nullspot.experiment.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = eval(out.stdout)  # a printed list of module names
    assert set(loaded) <= {"nullspot.experiment.cli", "nullspot.experiment.errors"}, loaded


def _tune(path):
    f = np.linspace(250e3, 450e3, 20)
    return io.write_tune(path, f, 1e-3 + 0 * f, 0 * f)


def test_collect_files_same_rules_for_every_kind(tmp_path):
    """Duplicate positions are an error naming both files; a log row without a position is
    skipped and named; an unreadable file is skipped with the reader's reason."""
    for k in range(3):
        _tune(tmp_path / f"Tune_S_X{k * 1000}_{k:04d}.txt")
    (tmp_path / "img_X5000_0000.dat").write_text("x")
    io.write_log(tmp_path / "log.csv", [{"position_x_um": 1.0}, {"position_x_um": float("nan")},
                                        {"position_x_um": 3.0}])

    def read(p):
        if p.suffix == ".dat":
            raise DataFormatError("not a tune")
        return io.read_tune(p)

    with pytest.warns(DataWarning, match="has no position"):
        fc = io.collect_files([tmp_path], kind="widget", patterns=[("Tune*.txt",)], read=read,
                              log=tmp_path / "log.csv", positions_from="log")  # names disagree
    assert list(fc.positions_um) == [1.0, 3.0] and fc.position_source == "log"
    assert [p.name for p in fc.paths] == ["Tune_S_X0_0000.txt", "Tune_S_X2000_0002.txt"]
    assert "line 3" in fc.skipped[0]["reason"]
    with pytest.raises(DataFormatError, match=r"two widgets at position 1 µm: Tune_S_X0_0000.txt, "
                                              r"Tune_S_X1000_0001.txt"):
        io.collect_files(sorted(tmp_path.glob("Tune*")), kind="widget", patterns=[], read=read,
                         positions_um=[1, 1, 2])
    with pytest.warns(DataWarning, match="not a tune"):
        fc = io.collect_files([tmp_path / "img_X5000_0000.dat", *sorted(tmp_path.glob("Tune*"))],
                              kind="widget", patterns=[], read=read)
    assert fc.skipped[0]["reason"].endswith("not a tune") and len(fc.datasets) == 3
    with pytest.raises(DataFormatError, match="no readable widget file among the inputs: "
                                              "img_X5000_0000.dat"):
        io.collect_files([tmp_path / "img_X5000_0000.dat"], kind="widget", patterns=[], read=read,
                         positions_um=[0.0])


def test_zero_helpers():
    """First zero by linear interpolation (exact on a line), a zero sample counts, none → None;
    sign changes with and without zeros."""
    from nullspot.experiment.roots import first_zero, sign_changes

    x = np.linspace(0.0, 1.0, 11)
    assert first_zero(x, 0.37 - x) == pytest.approx(0.37, abs=1e-12)
    assert first_zero(x, np.r_[1.0, 0.0, 1.0, np.ones(8)]) == pytest.approx(0.1)
    assert first_zero(x, 1.0 + x) is None
    y = np.array([1.0, 0.0, -1.0, 2.0])
    assert list(sign_changes(y)) == [2] and list(sign_changes(y, include_zeros=True)) == [0, 1, 2]


def test_bad_arguments_are_parameter_errors(tmp_path):
    """A bad argument is the core's ParameterError (a ValueError), not a data error."""
    from nullspot.errors import ParameterError
    from nullspot.experiment import domain_means

    mask = np.zeros((8, 8), bool)
    mask[:, :4] = True
    with pytest.raises(ParameterError, match="projection must be 'axis' or 'cos', got 'sin'"):
        domain_means(np.ones((8, 8)), np.zeros((8, 8)), mask, projection="sin", wall_margin_px=0)
    with pytest.raises(ParameterError, match="line_ending"):
        io.write_tune(tmp_path / "t.txt", [1.0, 2.0], [1.0, 1.0], line_ending="\t")
    with pytest.raises(ParameterError, match="note key"):
        io.format_note({"a:b": 1})
