"""Write figures to disk: DIR/NAME.png and DIR/NAME.nc, each atomically; or redraw PNGs from .nc files.

Figures are independent tasks on the local pool (fork: workers inherit the imported modules), the
slow ones first so that two workers finish together; figures that share a computation
(:data:`~nullspot.figures.registry.TOGETHER`) are one task.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from ..errors import ParameterError
from ..parallel import run_tasks
from ..store import StoreError, write_netcdf
from .registry import build, draw, groups, import_all, missing_extra, names

#: Relative cost of each figure on the pool, ~CPU s × 10 to compute, draw and save it with a warm
#: fem3d cache (measured serially in one process, one BLAS thread, 2026-12-18; the pool takes the
#: costly ones first so that the two workers finish together). The 3-D figures (fig5, S14, S15) are
#: placed first whatever they cost warm: with a cold cache they take minutes.
COST = {"figS14": 100, "fig5": 95, "figS15": 90, "figS11": 13, "fig2a": 12.5, "figS10": 10, "figS3": 8.5, "figS9": 8,
        "figS16": 7.5, "fig1": 6.7, "figS17": 6.6, "figS2": 5, "fig2c": 3.8, "figS13": 3.4, "fig2b": 3}
SKIP_MESSAGE = {"fem3d": "skipped: the fem3d extra is not installed (pip install 'nullspot[fem3d]')"}


def lay_out(fig, dpi: float | None = None) -> None:
    """Run ``fig``'s layout engine once at the saving resolution and freeze the result.

    ``savefig`` with a layout engine draws the whole figure twice: a dry run (layout, then every
    artist drawn without output) and the real one. Executing the engine here and switching it
    off draws once; the layout is the one ``savefig`` computes (same engine, same dpi), so the
    pixels are the same.
    """
    import matplotlib

    engine = fig.get_layout_engine()
    if engine is None:
        return
    saved_dpi = fig.dpi
    fig.set_dpi(matplotlib.rcParams["savefig.dpi"] if dpi is None else dpi)
    try:
        engine.execute(fig)
    finally:
        fig.set_dpi(saved_dpi)
    with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)  # no engine at all: savefig then draws once


@contextmanager
def tick_memo():
    """Within the block, each axis computes its ticks and their label boxes once per state.

    Constrained layout and the draw ask every axis for its ticks (locator, formatter, one
    ``Tick`` per location) and their label extents many times over: once per spine, once for
    the axis, and once per sibling of a shared axis (n² for a grid of n shared axes), each time
    recomputing the same thing. The result of ``Axis._update_ticks`` and
    ``Axis._get_ticklabel_bboxes`` depends only on the axis, its view interval, its axes' box in
    pixels and the figure's dpi (all part of the key), so inside a block where nothing else
    changes — laying out and saving a finished figure — the first result is reused: the same
    pixels (``tests/test_figures.py`` compares them), ~20 % less layout-and-save time.
    Without those private methods (another matplotlib) the block is a no-op.
    """
    import matplotlib.axis as maxis

    update, boxes = (getattr(maxis.Axis, n, None) for n in ("_update_ticks", "_get_ticklabel_bboxes"))
    if update is None or boxes is None:
        yield
        return
    memo: dict = {}

    def state(axis) -> tuple:
        ax = axis.axes
        return id(axis), tuple(axis.get_view_interval()), tuple(ax.bbox.bounds), ax.figure.dpi

    def update_ticks(axis):
        key = ("ticks", *state(axis))
        if key not in memo:
            memo[key] = (axis, update(axis))  # the axis is kept so that its id stays its own
        return list(memo[key][1])

    def label_boxes(axis, ticks, renderer=None):
        key = ("boxes", *state(axis), *map(id, ticks))
        if key not in memo:
            memo[key] = (axis, ticks, boxes(axis, ticks, renderer))
        return tuple(list(b) for b in memo[key][2])

    maxis.Axis._update_ticks, maxis.Axis._get_ticklabel_bboxes = update_ticks, label_boxes
    try:
        yield
    finally:
        maxis.Axis._update_ticks, maxis.Axis._get_ticklabel_bboxes = update, boxes


def save_png(fig, path: Path) -> Path:
    """Save and close ``fig`` as ``path`` atomically."""
    import matplotlib.pyplot as plt

    from ..atomic import write_with

    try:
        with tick_memo():
            lay_out(fig)
            # zlib level 1: the same pixels (PNG is lossless), ~10 % less save time, ~25 % larger files
            return write_with(path, lambda tmp: fig.savefig(tmp, format="png", pil_kwargs={"compress_level": 1}),
                              option="--out")
    finally:
        plt.close(fig)


def _render(args: tuple[tuple[str, ...], str]) -> list[tuple[str, str, str]]:
    names_, out = args
    outdir = Path(out)
    done = []
    for name in names_:
        fig, ds = build(name)
        png = save_png(fig, outdir / f"{name}.png")
        nc = write_netcdf(ds, outdir / f"{name}.nc")
        done.append((name, str(png), str(nc)))
    return done


def _redraw(args: tuple[tuple[str], str, str]) -> list[tuple[str, str, str]]:
    (name,), nc, out = args
    import xarray as xr

    try:
        with xr.open_dataset(nc) as ds:
            ds.load()
    except (OSError, ValueError) as exc:
        raise StoreError(f"cannot read {nc}: {exc}") from None
    png = save_png(draw(name, ds), Path(out) / f"{name}.png")
    return [(name, str(png), nc)]


def _chosen(only: list[str] | None) -> list[str]:
    chosen = list(only) if only else names()
    unknown = [n for n in chosen if n not in names()]
    if unknown:
        raise ParameterError(f"--only: unknown figure name(s) {', '.join(unknown)}; choose from {', '.join(names())}")
    return chosen


def _outdir(out: str | Path) -> Path:
    outdir = Path(out)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"cannot create {outdir}: {exc.strerror or exc}") from None
    return outdir


def warm_up() -> None:
    """Pay, once in this process, the first-use costs every forked worker would pay on its own:
    the figure modules, xarray's first Dataset (it imports dask to recognise duck arrays), the
    first netCDF write (the netCDF4 backend) and matplotlib's first saved figure (fonts, mathtext)."""
    import io
    import tempfile

    import matplotlib.pyplot as plt
    import numpy as np
    import xarray as xr

    import_all()
    with tempfile.TemporaryDirectory(prefix="nullspot-warm-up-") as tmp:
        write_netcdf(xr.Dataset({"v": ("x", np.zeros(2), {"units": "1"})}), Path(tmp) / "warm-up.nc")
    fig, ax = plt.subplots(figsize=(2, 2), constrained_layout=True)
    ax.semilogx([1e-3, 1e9], [0.0, 1.0], label="µ−")
    ax.legend()
    ax.set_title("k* (N/m)")
    lay_out(fig)
    fig.savefig(io.BytesIO(), format="png")
    plt.close(fig)


@contextmanager
def quiet_gc(young: int = 50_000):
    """Within the block, the cyclic garbage collector leaves the objects that exist at its start
    alone (``gc.freeze``) and runs its youngest generation every ``young`` allocations instead of
    every 700.

    Drawing a figure allocates hundreds of thousands of small objects (ticks, texts, paths,
    transforms); with the default thresholds the collector ran ~600 times over all figures,
    including full passes over the ~170 000 objects of the imported modules, ~1.5 s of CPU
    (~10 % of the run). Frozen before the pool forks, those objects are also left untouched in
    the workers (no copy-on-write of their pages). Restored on exit.
    """
    import gc

    threshold = gc.get_threshold()
    gc.freeze()
    gc.set_threshold(young, *threshold[1:])
    try:
        yield
    finally:
        gc.set_threshold(*threshold)
        gc.unfreeze()


def _run(func, tasks: list[tuple], workers, scheduler, progress) -> list[tuple[str, str, str]]:
    """Run figure tasks (each starts with its tuple of figure names), the costly ones first; the
    (name, png, nc) results in the order of ``tasks``."""
    order = sorted(range(len(tasks)), key=lambda i: -sum(COST.get(n, 1) for n in tasks[i][0]))
    if len(tasks) > 1 and workers != 1 and scheduler is None:
        warm_up()  # once here, inherited by the forked workers
    with quiet_gc():
        res = run_tasks(func, [tasks[i] for i in order], workers=workers, scheduler=scheduler, progress=progress,
                        desc="figures")
    back = [None] * len(tasks)
    for i, r in zip(order, res):
        back[i] = r
    return [row for r in back for row in r]


def render(out: str | Path, only: list[str] | None = None, *, workers: int | None = None,
           scheduler: str | None = None, progress: bool = False) -> list[tuple[str, str, str]]:
    """Render the chosen figures (default all) into ``out``; returns (name, png, nc) per figure.

    A figure whose extra is not installed is not rendered: its entry is (name, "", reason).
    """
    chosen = _chosen(only)
    outdir = _outdir(out)
    skipped = {n: SKIP_MESSAGE[e] for n in chosen if (e := missing_extra(n))}
    todo = [(g, str(outdir)) for g in groups([n for n in chosen if n not in skipped])]
    done = {r[0]: r for r in _run(_render, todo, workers, scheduler, progress)}
    return [done[n] if n in done else (n, "", skipped[n]) for n in chosen]


def redraw(folder: str | Path, only: list[str] | None = None, out: str | Path | None = None, *,
           workers: int | None = None, progress: bool = False) -> list[tuple[str, str, str]]:
    """Redraw DIR/NAME.png from DIR/NAME.nc alone for every figure whose .nc is in ``folder``.

    PNGs go to ``out`` (default: ``folder``); returns (name, png, nc) per figure redrawn.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ParameterError(f"--from-nc {folder}: not a folder")
    chosen = _chosen(only)
    found = [n for n in chosen if (folder / f"{n}.nc").is_file()]
    if only:
        missing = [n for n in chosen if n not in found]
        if missing:
            raise ParameterError(f"--from-nc {folder}: no {', '.join(f'{n}.nc' for n in missing)}")
    if not found:
        raise ParameterError(f"--from-nc {folder}: no figure .nc files ({', '.join(names())})")
    outdir = _outdir(out if out is not None else folder)
    return _run(_redraw, [((n,), str(folder / f"{n}.nc"), str(outdir)) for n in found], workers, None, progress)
