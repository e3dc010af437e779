"""Result files: atomic netCDF writes and a resumable store of finished sweep chunks.

A long sweep writes every finished chunk to ``OUT.partial/`` as it completes; only when all are
done is ``OUT`` written (to a temporary name, then renamed), and the partial folder removed. An
interrupted sweep therefore never leaves a complete-looking ``OUT``, and ``--resume`` continues
from the chunks it finished, provided the sweep parameters (the signature) are the same.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import xarray as xr

from .errors import NullspotError


class StoreError(NullspotError, OSError):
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


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    """Write ``ds`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        try:
            _netcdf_safe(ds).to_netcdf(tmp)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    except OSError as exc:
        raise StoreError(f"cannot write {path}: {exc.strerror or exc}") from None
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
        meta = self.dir / "meta.json"
        if self.dir.exists():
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
        else:
            try:
                self.dir.mkdir(parents=True)
                meta.write_text(json.dumps({"signature": self.sig, "params": params}, default=repr))
            except OSError as exc:
                raise StoreError(f"cannot create {self.dir}: {exc.strerror or exc}") from None

    def _chunk(self, i: int) -> Path:
        return self.dir / f"chunk_{i:05d}.json"

    def done(self) -> set[int]:
        """Indices of the chunks already finished."""
        return {int(p.stem.split("_")[1]) for p in self.dir.glob("chunk_*.json")}

    def save(self, i: int, result: dict[str, Any]) -> None:
        """Store one chunk's result (JSON-serialisable dict) atomically."""
        path = self._chunk(i)
        tmp = path.with_suffix(".tmp")
        try:
            tmp.write_text(json.dumps(result))
            os.replace(tmp, path)
        except OSError as exc:
            raise StoreError(f"cannot write {path}: {exc.strerror or exc}") from None

    def load(self, i: int) -> dict[str, Any]:
        return json.loads(self._chunk(i).read_text())

    def finish(self, ds: xr.Dataset) -> Path:
        """Write the complete result and drop the partial folder."""
        path = write_netcdf(ds, self.out)
        shutil.rmtree(self.dir, ignore_errors=True)
        return path
