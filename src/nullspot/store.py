"""Result files: atomic netCDF writes and a resumable store of finished sweep chunks.

A long sweep writes every finished chunk to ``OUT.partial/`` as it completes; only when all are
done is ``OUT`` written (to a temporary name, then renamed), and the partial folder removed. An
interrupted sweep therefore never leaves a complete-looking ``OUT``, and ``--resume`` continues
from the chunks it finished, provided the sweep parameters (the signature) are the same.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import shutil
from pathlib import Path
from typing import Any

import xarray as xr

from .atomic import OutputError, atomic_output, clean_leftovers, folder_lock, write_atomic


class StoreError(OutputError):
    """An output file or partial store cannot be written or resumed."""


def _netcdf_safe(ds: xr.Dataset) -> xr.Dataset:
    """Split complex variables into _real/_imag and make attrs netCDF-compatible."""
    out = ds.copy()
    for name in list(out.data_vars):
        if out[name].dtype.kind == "c":
            da = out[name]
            out[f"{name}_real"] = da.real.assign_attrs(da.attrs)
            out[f"{name}_imag"] = da.imag.assign_attrs(da.attrs)
            out = out.drop_vars(name)
    for obj in [out, *out.variables.values()]:
        for k, v in list(obj.attrs.items()):
            obj.attrs[k] = _attr(v)
    return out


def _attr(v: Any) -> Any:
    """netCDF attributes hold numbers, strings or numeric lists; anything else becomes JSON."""
    if isinstance(v, bool):
        return int(v)
    if v is None:
        return "none"
    if isinstance(v, (list, tuple)) and v and all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in v):
        return list(v)
    if isinstance(v, (dict, list, tuple)):
        return json.dumps(v)
    return v


def write_netcdf(ds: xr.Dataset, path: str | Path, *, option: str = "--out") -> Path:
    """Write ``ds`` to ``path`` atomically (:func:`nullspot.atomic.atomic_output`: an exclusive
    temporary file in the same folder, fsync, rename); any OS or netCDF failure is one
    :class:`~nullspot.atomic.OutputError` and leaves neither a partial file nor a temporary one."""
    path = Path(path)
    with atomic_output(path, option=option) as tmp:
        _netcdf_safe(ds).to_netcdf(tmp)
    return path


def read_netcdf(path: str | Path) -> xr.Dataset:
    """Read a file written by :func:`write_netcdf`, recombining complex variables."""
    ds = xr.load_dataset(path)
    for name in list(ds.data_vars):
        if name.endswith("_real") and name[:-5] + "_imag" in ds:
            base = name[:-5]
            ds[base] = (ds[name] + 1j * ds[base + "_imag"]).assign_attrs(ds[name].attrs)
            ds = ds.drop_vars([name, base + "_imag"])
    return ds


def signature(params: dict[str, Any]) -> str:
    """A stable hash of the parameters that define a sweep."""
    text = json.dumps(params, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class ChunkStore:
    """Finished chunks of a sweep in ``OUT.partial/``, written one atomic file each."""

    def __init__(self, out: str | Path, params: dict[str, Any], resume: bool) -> None:
        self.out = Path(out)
        self.dir = self.out.with_name(self.out.name + ".partial")
        self.sig = signature(params)
        self._lock = contextlib.ExitStack()
        try:
            self._open(self.dir / "meta.json", params, resume)
        except BaseException:
            self._lock.close()
            raise

    def _open(self, meta: Path, params: dict[str, Any], resume: bool) -> None:
        try:
            self.dir.mkdir(parents=True)
            created = True
        except FileExistsError:  # an earlier run's (or one that created it a moment ago)
            created = False
        except OSError as exc:
            raise StoreError(f"cannot create {self.dir}: {exc.strerror or exc}") from None
        # the one lock of the store, taken before anything is read or written: a live run that
        # holds it is said before anything else
        self._lock.enter_context(folder_lock(self.dir, what="partial sweep"))
        if created:
            try:
                write_atomic(meta, json.dumps({"signature": self.sig, "params": params}, default=repr), option="--out")
            except OutputError:  # nothing was stored: leave no half-made store behind
                shutil.rmtree(self.dir, ignore_errors=True)
                raise
            return
        if not resume:
            raise StoreError(
                f"an interrupted run left {self.dir}; rerun with --resume to continue it, "
                "or delete that folder to start over"
            )
        try:
            old = json.loads(meta.read_text()).get("signature")
        except (OSError, ValueError):
            old = None
        if old != self.sig:
            raise StoreError(
                f"{self.dir} belongs to a run with different parameters; delete it or rerun with the "
                "original parameters"
            )
        clean_leftovers(self.dir)  # temporaries of a killed run (we hold the lock)

    def _chunk(self, i: int) -> Path:
        return self.dir / f"chunk_{i:05d}.json"

    def done(self) -> set[int]:
        """Indices of the chunks already finished."""
        return {int(p.stem.split("_")[1]) for p in self.dir.glob("chunk_*.json")}

    def save(self, i: int, result: dict[str, Any]) -> None:
        """Store one chunk's result (JSON-serialisable dict) atomically."""
        write_atomic(self._chunk(i), json.dumps(result), option="--out")

    def load(self, i: int) -> dict[str, Any]:
        return json.loads(self._chunk(i).read_text())

    def finish(self, ds: xr.Dataset) -> Path:
        """Write the complete result, drop the partial folder and release its lock."""
        path = write_netcdf(ds, self.out)
        shutil.rmtree(self.dir, ignore_errors=True)
        self.close()
        return path

    def close(self) -> None:
        """Release the partial folder's lock (the folder stays for ``--resume``)."""
        self._lock.close()
