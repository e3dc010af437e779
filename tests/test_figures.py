"""`nullspot figures`: every paper figure renders to PNG + netCDF, atomically, with its provenance;
each .nc alone redraws its PNG; the paper's reference bands are drawn and labelled "paper"."""

import numpy as np
import pytest
import xarray as xr

import nullspot.figures.fem as fem
from nullspot.cli import main
from nullspot.figures import names
from nullspot.figures.registry import data, draw
from nullspot.store import write_netcdf

EXPECTED = ["fig1", "fig2a", "fig2b", "fig2c", "fig5", "figS2", "figS3", "figS9", "figS10", "figS11", "figS13",
            "figS14", "figS15", "figS16", "figS17"]


def test_names_are_the_contract():
    assert names() == EXPECTED


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["figures", "--out", str(out), "--quiet"])
    return out, code, buf.getvalue().strip().splitlines()


def _present() -> list[str]:
    return [n for n in EXPECTED if n != "fig5" or fem.fem_available()]


def test_render_all(rendered):
    out, code, lines = rendered
    assert code == 0 and [ln.split(":")[0] for ln in lines] == EXPECTED
    for name in _present():
        png, nc = out / f"{name}.png", out / f"{name}.nc"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
        with xr.open_dataset(nc) as ds:
            assert ds.attrs["figure"] == name and any(k.startswith("panel_") for k in ds.attrs)
            no_units = [v for v in ds.variables if "units" not in ds[v].attrs]
            assert not no_units, (name, no_units)
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_from_nc_redraws_the_same_pngs(rendered, tmp_path, capsys):
    # the .nc files alone redraw every PNG, pixel for pixel (Agg is deterministic for equal input)
    out, _, _ = rendered
    redo = tmp_path / "redo"
    assert main(["figures", "--from-nc", str(out), "--out", str(redo), "--quiet"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines] == _present()
    import matplotlib.image as mpimg

    for name in _present():
        a, b = mpimg.imread(out / f"{name}.png"), mpimg.imread(redo / f"{name}.png")
        assert a.shape == b.shape and np.array_equal(a, b), name


@pytest.mark.parametrize("name", ["fig2a", "figS3", "figS17"])
def test_tick_memo_keeps_the_pixels(rendered, name, tmp_path):
    # the per-state tick memo of save_png (shared grid, colour bar, twin axes) changes no pixel
    import matplotlib.image as mpimg

    from nullspot.figures.render import lay_out, save_png

    with xr.open_dataset(rendered[0] / f"{name}.nc") as ds:
        ds.load()
    plain = draw(name, ds)
    lay_out(plain)
    plain.savefig(tmp_path / "plain.png", format="png")
    save_png(draw(name, ds), tmp_path / "memo.png")
    a, b = mpimg.imread(tmp_path / "plain.png"), mpimg.imread(tmp_path / "memo.png")
    assert a.shape == b.shape and np.array_equal(a, b)


def _signature(fig) -> list:
    """What each axes shows: line data, collection offsets, image arrays, patches, texts, legend."""
    sig = []
    for ax in fig.axes:
        texts = [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()] + [t.get_text() for t in ax.texts]
        leg = ax.get_legend()
        sig.append({
            "lines": [(np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float), ln.get_label())
                      for ln in ax.lines],
            "offsets": [np.asarray(c.get_offsets()) for c in ax.collections],
            "images": [np.asarray(im.get_array()) for im in ax.images],
            "patches": [p.get_extents().bounds for p in ax.patches],
            "texts": texts, "legend": [t.get_text() for t in leg.get_texts()] if leg else [],
            "limits": (ax.get_xlim(), ax.get_ylim())})
    return sig + [[t.get_text() for t in fig.texts]]


def _same(a, b, where=""):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(np.ma.filled(a.astype(float), np.nan) if a.dtype.kind in "fiu" else a,
                                      np.ma.filled(b.astype(float), np.nan) if b.dtype.kind in "fiu" else b, err_msg=where)
    else:
        assert a == b, where


@pytest.mark.parametrize("name", ["fig1", "fig2c", "figS3", "figS17"])
def test_redrawn_figure_has_the_same_artists(name, tmp_path):
    import matplotlib.pyplot as plt

    ds = data(name)
    original = draw(name, ds)
    with xr.open_dataset(write_netcdf(ds, tmp_path / f"{name}.nc")) as back:
        redrawn = draw(name, back.load())
    _same(_signature(original), _signature(redrawn), name)
    plt.close("all")


def _legend_texts(fig) -> str:
    return " | ".join(t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()) + \
        " | ".join(t.get_text() for lg in fig.legends for t in lg.get_texts())


@pytest.mark.parametrize("name,labels", [
    ("figS9", ["paper (FE): separation 2.5–3.5", "paper (FE): rebound 0.14–0.2"]),
    ("figS10", ["paper (FE): separation 2.5–3.5", "paper (FE): rebound 0.14–0.2", "paper: k_cone ≈ 2 kN/m"]),
    ("figS17", ["paper (FE): separation (µm) 2.5–3.5", "paper (FE): rebound 0.14–0.2"]),
    ("figS3", ["paper: onset ≈ 2.7 kN/m", "D-ESBS runs off the free end"]),
])
def test_paper_reference_bands_are_drawn(rendered, name, labels):
    import matplotlib.pyplot as plt

    with xr.open_dataset(rendered[0] / f"{name}.nc") as ds:
        fig = draw(name, ds.load())
    text = _legend_texts(fig)
    for label in labels:
        assert label in text, (name, label, text)
    plt.close(fig)


def test_figS10_caption_states_the_k_cone_disagreement(rendered):
    # the paper's k_cone ≈ 2 kN/m against the rebound-matched 0.95 kN/m (scalar) and 0.37 kN/m (cone)
    import matplotlib.pyplot as plt

    with xr.open_dataset(rendered[0] / "figS10.nc") as ds:
        ds.load()
    assert ds.attrs["k2_for_rebound_0p17_n_per_m"] == pytest.approx(950, rel=0.05)
    assert ds.attrs["kcone_for_rebound_0p17_n_per_m"] == pytest.approx(370, rel=0.05)
    fig = draw("figS10", ds)
    cap = fig._supxlabel.get_text()
    assert "k_cone ≈ 2 kN/m" in cap and "0.95 kN/m" in cap and "0.37 kN/m" in cap
    plt.close(fig)


def test_boundary_minima_are_markers_not_curve_points():
    # where there is no interior minimum the curve has a gap and the point is a marker of its own
    import matplotlib.pyplot as plt

    from nullspot.figures.common import branch

    fig, ax = plt.subplots()
    k = np.array([1e2, 1e3, 1e4, 1e5])
    line = branch(ax, k, np.array([0.0, 3.0, 5.0, 0.0]), np.array(["boundary", "interior", "interior", "boundary"]))
    assert np.isnan(line.get_ydata()[[0, 3]]).all() and list(line.get_ydata()[1:3]) == [3.0, 5.0]
    marks = ax.lines[1]
    assert marks.get_linestyle() == "None" and list(marks.get_xdata()) == [1e2, 1e5]
    plt.close(fig)


def test_without_fem3d(monkeypatch, tmp_path, capsys):
    # fig5 is skipped with one line; S14a says in the figure that the 3-D overlay is not drawn
    import matplotlib.pyplot as plt

    monkeypatch.setattr(fem, "fem_available", lambda: False)
    assert main(["figures", "--out", str(tmp_path), "--only", "fig5", "--quiet", "--workers", "1"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("fig5: skipped") and "fem3d" in line and not list(tmp_path.iterdir())
    ds = data("figS14")
    assert "fem_shape" not in ds and "not installed" in ds.attrs["fem3d"]
    fig = draw("figS14", ds)
    assert any("not installed" in t.get_text() for t in fig.axes[0].texts)
    plt.close(fig)


def test_only_subset(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--only", "fig1,figS2", "--quiet", "--workers", "1"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig1.nc", "fig1.png", "figS2.nc", "figS2.png"]


@pytest.mark.parametrize("args,words", [
    (["figures"], "--out"), (["figures", "--from-nc", "/nonexistent/folder"], "not a folder"),
])
def test_bad_input(args, words, capsys):
    assert main(args) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_fem3d_cache_is_keyed_by_everything_the_result_depends_on(tmp_path):
    # one computation per distinct key (the probe's every field, not its name); the cached copy equals it
    import nullspot as ns
    from nullspot.fem3d.cache import cached

    calls = []

    def compute(v):
        calls.append(v)
        return xr.Dataset({"f": ("k", [v, 2 * v], {"units": "Hz"})})

    probe = ns.preset("multi75e-g")
    other = probe.replace(tip_height=probe.tip_height * 1.1)  # same name, another probe
    assert other.name == probe.name
    first = cached({"what": "t", "probe": probe.to_lab_units()}, lambda: compute(1.0), folder=tmp_path)
    again = cached({"what": "t", "probe": probe.to_lab_units()}, lambda: compute(9.0), folder=tmp_path)
    moved = cached({"what": "t", "probe": other.to_lab_units()}, lambda: compute(3.0), folder=tmp_path)
    assert calls == [1.0, 3.0]
    assert again.f.values.tolist() == first.f.values.tolist() == [1.0, 2.0] and moved.f.values.tolist() == [3.0, 6.0]
    assert again.f.attrs["units"] == "Hz" and len(list(tmp_path.glob("t-*.nc"))) == 2


_CACHE_WRITER = """
import sys, time, xarray as xr
from nullspot.fem3d.cache import cached
def compute():
    print("computing", flush=True)
    time.sleep(1.0)
    return xr.Dataset({"f": ("k", [7.0])})
cached({"what": "t"}, compute, folder=sys.argv[1])
"""


def test_fem3d_cache_waits_for_a_process_computing_the_same_entry(tmp_path):
    # the second caller blocks on the entry's lock (atomic.file_lock, wait=True) and reads the first's
    # result instead of computing it again; the lock file is gone afterwards
    import subprocess
    import sys

    from nullspot.fem3d.cache import cached

    writer = subprocess.Popen([sys.executable, "-c", _CACHE_WRITER, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout.readline().strip() == "computing"
        calls = []
        got = cached({"what": "t"}, lambda: calls.append(1) or xr.Dataset({"f": ("k", [-1.0])}), folder=tmp_path)
    finally:
        writer.wait(timeout=60)
    assert writer.returncode == 0 and calls == [] and got.f.values.tolist() == [7.0]
    assert not list(tmp_path.glob(".*.lock")) and len(list(tmp_path.glob("t-*.nc"))) == 1


def test_render_leaves_the_garbage_collector_as_it_found_it(tmp_path):
    # render() freezes the collector and raises its young threshold for the run (forked pool), then restores both
    import gc

    from nullspot.figures.render import render

    before = gc.get_threshold(), gc.get_freeze_count()
    rows = render(tmp_path, ["fig2b", "figS2"], workers=2)
    assert [r[0] for r in rows] == ["fig2b", "figS2"] and all((tmp_path / f"{n}.png").is_file() for n, _, _ in rows)
    assert (gc.get_threshold(), gc.get_freeze_count()) == before


_FORK_PROBE = """
import json, os, sys
for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.pop(v, None)
import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits
from nullspot.parallel import default_workers, run_tasks

def parent(_):
    return os.getppid()

def blas(_):
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

cpus = default_workers()
out = {"pid": os.getpid(), "cpus": cpus}
threadpool_limits(limits=cpus, user_api="blas")  # the parent: one BLAS thread per CPU (the library default)
out["parent"], out["workers"] = blas(0), run_tasks(blas, [0, 1], workers=2)
os.environ["OPENBLAS_NUM_THREADS"] = str(cpus)  # the user's choice: the workers keep the parent's
out["user"] = run_tasks(blas, [0, 1], workers=2)
out["bar"] = run_tasks(parent, [0, 1], workers=2, progress=True)  # last: tqdm's monitor thread outlives the bar
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def fork_probe():
    """The pool as a fresh process meets it (no other threads, NGSolve not loaded: it forks), in a subprocess."""
    import json
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    r = subprocess.run([sys.executable, "-c", _FORK_PROBE], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_progress_bar_keeps_the_fork_pool(fork_probe):
    # the progress bar (default `nullspot figures`) starts a tqdm monitor thread; created before the pool chose
    # its start method, it turned fork into forkserver and every worker re-imported everything (~2 s CPU each)
    assert fork_probe["bar"] == [fork_probe["pid"]] * 2


def test_pool_workers_share_the_cpus_with_blas(fork_probe):
    # OpenBLAS's own threads in every worker oversubscribed the CPUs (and spin while waiting): the figures' data
    # took ~3x the CPU; each of w workers gets cpus // w BLAS threads (at least one), the user's env choice wins
    cpus = fork_probe["cpus"]
    if not fork_probe["parent"]:
        pytest.skip("numpy's BLAS is not one threadpoolctl controls")
    if cpus < 2:
        pytest.skip("one CPU: a worker's share equals the parent's count")
    assert set(fork_probe["parent"]) == {cpus}
    assert all(c == cpus // 2 for r in fork_probe["workers"] for c in r), fork_probe
    assert all(c == cpus for r in fork_probe["user"] for c in r), fork_probe


def test_command_line_runs_one_blas_thread_unless_the_user_chose(monkeypatch):
    # the CLI's products are small: OpenBLAS's one-thread-per-CPU default cost `operating-points` 0.46 s CPU against 0.28
    import os

    from nullspot.cli import main
    from nullspot.parallel import _BLAS_ENV

    for v in _BLAS_ENV:
        monkeypatch.delenv(v, raising=False)
    assert main(["--help"]) == 0
    assert all(os.environ[v] == "1" for v in _BLAS_ENV)
    for v in _BLAS_ENV:
        monkeypatch.delenv(v, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # the user's count: kept, and carried to the other variables
    assert main(["--help"]) == 0
    assert all(os.environ[v] == "3" for v in _BLAS_ENV)
