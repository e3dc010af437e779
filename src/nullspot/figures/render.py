"""Write figures to disk: DIR/NAME.png and DIR/NAME.nc, each atomically."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import ParameterError
from ..parallel import run_tasks
from ..store import StoreError, write_netcdf
from .registry import build, names


def _render(args: tuple[str, str]) -> tuple[str, str, str]:
    name, out = args
    import matplotlib.pyplot as plt

    fig, ds = build(name)
    outdir = Path(out)
    png = outdir / f"{name}.png"
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".png", dir=outdir)
    os.close(fd)
    try:
        fig.savefig(tmp, format="png")
        os.replace(tmp, png)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    nc = write_netcdf(ds, outdir / f"{name}.nc")
    return name, str(png), str(nc)


def render(out: str | Path, only: list[str] | None = None, *, workers: int | None = None,
           scheduler: str | None = None, progress: bool = False) -> list[tuple[str, str, str]]:
    """Render the chosen figures (default all) into ``out``; returns (name, png, nc) per figure."""
    chosen = list(only) if only else names()
    unknown = [n for n in chosen if n not in names()]
    if unknown:
        raise ParameterError(f"unknown figure name(s) {', '.join(unknown)}; choose from {', '.join(names())}")
    outdir = Path(out)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"cannot create {outdir}: {exc.strerror or exc}") from None
    return run_tasks(_render, [(n, str(outdir)) for n in chosen], workers=workers, scheduler=scheduler,
                     progress=progress, desc="figures")
