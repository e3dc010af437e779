"""Faults (issue 15, items 6, 8, 9): kill -9 then resume, a full disk, planted symlinks, two writers.

* A sweep or an acquisition killed with SIGKILL and resumed gives the result of an uninterrupted
  run (the virtual instrument's noise included), leaves no temporary file, and its pool workers
  die with it.
* ENOSPC (or netCDF's HDF ``RuntimeError``) injected at the one writer (:mod:`nullspot.atomic`)
  gives one ``error:`` line, no partial file and no stray temporary; an older file is untouched.
* A symlink planted at an old predictable temporary path, at the destination or at a chunk path
  never redirects a write to its target.
* A second writer of a locked run folder gets an error naming the holder's pid; a killed holder's
  lock does not block the resume.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from nullspot import atomic
from nullspot.atomic import FolderLockedError, OutputError, folder_lock, write_atomic

from .test_fuzz_cli import run_main


def one_error(code: int, err: str, *words: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code != 0 and len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def temporaries(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if atomic.TEMP_SUFFIX in p.name or p.name.endswith(".tmp"))


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from nullspot.cli import main; sys.exit(main(sys.argv[1:]))", *args]


def _wait_for(predicate, timeout: float, proc=None) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the run ended before it could be killed: {proc.stderr.read()}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out waiting for the run to make progress")
        time.sleep(0.05)


def _kill_when(args: list[str], progressed) -> None:
    """Run the CLI with ``args`` in a subprocess and SIGKILL it once ``progressed()`` holds."""
    proc = subprocess.Popen(_cli(*map(str, args)), stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(progressed, 120, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != atomic.LOCK_NAME and p.name != "truth.json"}


# --------------------------------------------------------------------------------------------
# kill -9 during a run, then resume
# --------------------------------------------------------------------------------------------

ACQUIRE = ["acquire", "--positions", "0:8:1", "--loads", "500", "--seed", "3", "--quiet"]


def test_acquire_killed_then_resumed_equals_an_uninterrupted_run(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    code, _, err = run_main([*ACQUIRE, "--out", whole])
    assert code == 0, err
    _kill_when([*ACQUIRE, "--out", cut], lambda: len(list(cut.glob("L500nN/Tune_*.txt"))) >= 3)
    assert len(list(cut.glob("L500nN/Tune_*.txt"))) < 8  # really interrupted
    # a temporary left mid-write (as a kill during a write would) is cleaned by the next start
    (cut / "L500nN" / f".Tune_x.txt.99999999-0123456789ab{atomic.TEMP_SUFFIX}.txt").write_text("partial")
    code, _, err = run_main([*ACQUIRE, "--out", cut, "--resume"])
    assert code == 0, err
    assert temporaries(cut) == []
    a, b = _tree(whole), _tree(cut)
    assert a.keys() == b.keys()
    differ = [k for k in a if a[k] != b[k]]
    assert differ == [], differ  # byte-identical tunes, images and log (noise stream included)


SWEEP = ["sweep", "--k1-range", "1e3:1e5:100", "--no-refine", "--workers", "1", "--quiet"]


def test_sweep_killed_then_resumed_equals_an_uninterrupted_run(tmp_path):
    import xarray as xr

    from nullspot.store import read_netcdf

    whole, cut = tmp_path / "whole.nc", tmp_path / "cut.nc"
    code, _, err = run_main([*SWEEP, "--out", whole])
    assert code == 0, err
    partial = tmp_path / "cut.nc.partial"
    _kill_when([*SWEEP, "--out", cut], lambda: len(list(partial.glob("chunk_*.json"))) >= 1)
    assert not cut.exists() and partial.is_dir()
    code, _, err = run_main([*SWEEP, "--out", cut])
    one_error(code, err, "--resume")  # an interrupted run is never silently restarted
    code, _, err = run_main([*SWEEP, "--out", cut, "--resume"])
    assert code == 0, err
    assert not partial.exists() and temporaries(tmp_path) == []
    a, b = read_netcdf(whole), read_netcdf(cut)
    xr.testing.assert_identical(a, b)


def test_pool_workers_die_with_their_parent(tmp_path):
    script = textwrap.dedent("""
        import os, sys, time
        from nullspot.parallel import run_tasks

        def slow(i):
            # one write of < PIPE_BUF bytes is atomic: print() writes the pid and the newline
            # separately, and two workers' lines could interleave into one ("2617426175")
            os.write(1, f"{os.getpid()}\\n".encode())
            time.sleep(60)

        if __name__ == "__main__":
            run_tasks(slow, list(range(2)), workers=2)
    """)
    (tmp_path / "pool.py").write_text(script)
    proc = subprocess.Popen([sys.executable, str(tmp_path / "pool.py")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        workers = []
        while len(workers) < 2:
            line = proc.stdout.readline()
            assert line, f"the pool script ended early: {proc.stderr.read()}"
            workers += [int(w) for w in line.split()]
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()

    def alive(pid: int) -> bool:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                return fh.read().split(")")[-1].split()[0] != "Z"
        except FileNotFoundError:
            return False

    t0 = time.monotonic()
    while any(alive(p) for p in workers) and time.monotonic() - t0 < 20:  # issue: > 60 s before
        time.sleep(0.05)
    assert not any(alive(p) for p in workers), "pool workers outlived their killed parent"


# --------------------------------------------------------------------------------------------
# a full disk and netCDF failures at the writer
# --------------------------------------------------------------------------------------------

def _full_disk(monkeypatch):
    def enospc(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(atomic.os, "fsync", enospc)


@pytest.mark.parametrize("case", ["calibrate", "sweep", "map-png", "analyze-sweep", "map-nc"])
def test_full_disk_gives_one_line_and_no_file(case, tmp_path, monkeypatch, virtual_sweep):
    args, target, option = {
        "calibrate": (["calibrate", "--f1-khz", "75", "--out", tmp_path / "p.toml"], "p.toml", "--out"),
        "sweep": (["sweep", "--k1-range", "1e3:1e4:3", "--no-refine", "--workers", "1", "--quiet",
                   "--out", tmp_path / "s.nc"], "s.nc", "--out"),
        "map-png": (["map", "--n-frequencies", "8", "--png", tmp_path / "m.png"], "m.png", "--png"),
        "map-nc": (["map", "--n-frequencies", "8", "--out", tmp_path / "m.nc"], "m.nc", "--out"),
        "analyze-sweep": (["analyze-sweep", virtual_sweep, "--out", tmp_path / "a.nc"], "a.nc", "--out"),
    }[case]
    (tmp_path / target).write_bytes(b"previous")
    _full_disk(monkeypatch)
    code, _, err = run_main(args)
    one_error(code, err, option, "No space left")
    assert (tmp_path / target).read_bytes() == b"previous"
    assert temporaries(tmp_path) == []
    monkeypatch.undo()
    if case == "sweep":  # the interrupted store is kept for --resume, not a stray file
        args = [*args, "--resume"]
    code, _, err = run_main(args)
    assert code == 0, err
    assert (tmp_path / target).read_bytes() != b"previous" and temporaries(tmp_path) == []


def test_netcdf_runtime_error_is_one_line_and_no_file(tmp_path, monkeypatch):
    import xarray as xr

    def hdf_error(self, path=None, *a, **k):
        Path(path).write_bytes(b"CDF\x01 half a file")
        raise RuntimeError("NetCDF: HDF error")
    monkeypatch.setattr(xr.Dataset, "to_netcdf", hdf_error)
    code, _, err = run_main(["map", "--n-frequencies", "8", "--out", tmp_path / "m.nc"])
    one_error(code, err, "--out", "HDF error")
    assert list(tmp_path.iterdir()) == []


def test_output_mode_is_the_users_normal_mode(tmp_path):
    mask = os.umask(0o027)
    try:
        write_atomic(tmp_path / "a.txt", "x")
    finally:
        os.umask(mask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640


@pytest.mark.parametrize("bad", ["folder", "missing folder", "read-only folder", "suffix"])
def test_bad_output_paths(bad, tmp_path, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    target = {"folder": tmp_path, "missing folder": tmp_path / "no" / "x.png", "read-only folder": ro / "x.png",
              "suffix": tmp_path / "x.jpg2"}[bad]
    if bad == "read-only folder":
        ro.chmod(0o500)
        if os.access(ro, os.W_OK):  # root ignores the mode: refuse the creation as the kernel would
            def denied(path):
                raise PermissionError(errno.EACCES, "Permission denied", str(path))
            monkeypatch.setattr(atomic, "_create_temp", denied)
    try:
        code, _, err = run_main(["map", "--n-frequencies", "8", "--png", target])
        one_error(code, err, "--png")
        assert temporaries(tmp_path) == [] and not any(p.suffix == ".png" for p in tmp_path.rglob("*"))
    finally:
        ro.chmod(0o700)


# --------------------------------------------------------------------------------------------
# planted symlinks
# --------------------------------------------------------------------------------------------

def test_planted_symlinks_in_a_run_folder_never_redirect_a_write(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    run = tmp_path / "run"
    code, _, err = run_main(["acquire", "--out", run, "--positions", "0:2:1", "--loads", "500", "--quiet",
                             "--fail-at-step", "3"])
    assert code != 0  # an interrupted run (injected failure after the first position)
    # the old predictable temporary names, and the destinations themselves, now point at the victim
    for name in (".run.json.tmp", ".truth.json.tmp", "L500nN/.window.json.tmp", "truth.json"):
        p = run / name
        if p.exists() or p.is_symlink():
            p.unlink()
        p.symlink_to(victim)
    for p in (run / "L500nN").glob("LaserSweep_log*.csv"):
        (run / "L500nN" / f".{p.name}.tmp").symlink_to(victim)
    code, _, err = run_main(["acquire", "--out", run, "--positions", "0:2:1", "--loads", "500", "--quiet",
                             "--resume"])
    assert code == 0, err
    assert victim.read_text() == "precious"
    assert not (run / "truth.json").is_symlink() and json.loads((run / "truth.json").read_text())
    assert not [p for p in run.rglob("*") if p.is_symlink()]  # the planted links were cleaned


def test_planted_symlink_in_a_chunk_store(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "s.nc"
    partial = tmp_path / "s.nc.partial"
    args = ["sweep", "--k1-range", "1e3:1e4:3", "--no-refine", "--workers", "1", "--quiet", "--out", out]
    code, _, err = run_main([*args[:-2], "--out", out, "--k1-range", "1e3:1e4:3"])
    assert code == 0, err
    # an interrupted store (meta only) with links at the old chunk temporary and at the chunk itself
    from nullspot.store import ChunkStore
    from nullspot.studies.sweeps import SweepSpec  # noqa: F401  (the store's caller)

    store = ChunkStore(tmp_path / "t.nc", {"x": 1}, resume=False)
    store.close()
    (tmp_path / "t.nc.partial" / "chunk_00000.tmp").symlink_to(victim)
    (tmp_path / "t.nc.partial" / "chunk_00000.json").symlink_to(tmp_path / "nowhere.json")
    store = ChunkStore(tmp_path / "t.nc", {"x": 1}, resume=True)
    store.save(0, {"k1": [1.0]})
    store.close()
    assert victim.read_text() == "precious"
    assert not (tmp_path / "t.nc.partial" / "chunk_00000.json").is_symlink()
    assert not partial.exists()


def test_temporary_is_never_opened_through_a_link(tmp_path, monkeypatch):
    """Even a planted link at the exact random name is not followed (O_EXCL | O_NOFOLLOW)."""
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    names = iter(["aaaaaaaaaaaa", "bbbbbbbbbbbb"])
    import secrets

    monkeypatch.setattr(secrets, "token_hex", lambda n: next(names))
    (tmp_path / f".out.txt.{os.getpid()}-aaaaaaaaaaaa{atomic.TEMP_SUFFIX}.txt").symlink_to(victim)
    write_atomic(tmp_path / "out.txt", "new")
    assert victim.read_text() == "precious" and (tmp_path / "out.txt").read_text() == "new"


# --------------------------------------------------------------------------------------------
# two writers of one run folder
# --------------------------------------------------------------------------------------------

HOLD = textwrap.dedent("""
    import sys, time
    from nullspot.atomic import folder_lock
    with folder_lock(sys.argv[1]):
        print("locked", flush=True)
        time.sleep(60)
""")


def test_second_writer_gets_the_holders_pid_and_a_killed_holder_blocks_nothing(tmp_path):
    run = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(run)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        for extra in ([], ["--resume"]):
            code, _, err = run_main(["acquire", "--out", run, "--positions", "0:2:1", "--loads", "500",
                                     "--quiet", *extra])
            one_error(code, err, f"pid {holder.pid}")
        code, _, err = run_main(["acquire", "--out", run, "--positions", "0:2:1", "--loads", "500", "--quiet",
                                 "--adaptive-tol-um", "5"])
        one_error(code, err, f"pid {holder.pid}")
        holder.send_signal(signal.SIGKILL)
        holder.wait(10)
    finally:
        if holder.poll() is None:
            holder.kill()
    code, _, err = run_main(["acquire", "--out", run, "--positions", "0:2:1", "--loads", "500", "--quiet",
                             "--resume"])
    assert code == 0, err


def test_two_sweeps_into_one_store(tmp_path):
    from nullspot.store import ChunkStore

    first = ChunkStore(tmp_path / "s.nc", {"x": 1}, resume=False)
    try:
        for resume in (False, True):
            with pytest.raises(FolderLockedError, match=f"pid {os.getpid()}"):
                ChunkStore(tmp_path / "s.nc", {"x": 1}, resume=resume)
    finally:
        first.close()
    ChunkStore(tmp_path / "s.nc", {"x": 1}, resume=True).close()


def test_lock_in_process():
    import tempfile

    with tempfile.TemporaryDirectory() as d, folder_lock(d):
        with pytest.raises(FolderLockedError, match=str(os.getpid())), folder_lock(d):
            pass
    assert issubclass(FolderLockedError, OutputError)


# --------------------------------------------------------------------------------------------
# fixtures
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def virtual_sweep(tmp_path_factory):
    run = tmp_path_factory.mktemp("faults") / "run"
    code, _, err = run_main(["acquire", "--out", run, "--positions", "0:4:1", "--loads", "500", "--quiet"])
    assert code == 0, err
    return run / "L500nN"


def test_no_nan_sneaks_through(tmp_path):
    """The writer refuses nothing it should accept: a NaN in a dataset is data, written as such."""
    import xarray as xr

    from nullspot.store import read_netcdf, write_netcdf

    ds = xr.Dataset({"v": ("i", np.array([1.0, np.nan]))})
    write_netcdf(ds, tmp_path / "n.nc")
    assert np.isnan(read_netcdf(tmp_path / "n.nc").v.values[1])


def test_a_killed_writers_temporary_is_cleaned_at_the_next_write(tmp_path):
    """A temporary whose writer died goes at the next process's first write into that folder; a
    live writer's stays (each temporary's name carries its writer's pid)."""
    dead_pid = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout.strip()
    dead = tmp_path / f".m.nc.{dead_pid}-0123456789ab{atomic.TEMP_SUFFIX}.nc"
    dead.write_bytes(b"half a netCDF")
    live = tmp_path / f".m.nc.{os.getppid()}-ba9876543210{atomic.TEMP_SUFFIX}.nc"
    live.write_bytes(b"being written")
    write_atomic(tmp_path / "m.nc", b"whole")
    assert not dead.exists() and live.exists()
    assert (tmp_path / "m.nc").read_bytes() == b"whole"


def test_a_folder_is_swept_once_per_process(tmp_path, monkeypatch):
    """The writes into one folder look for dead writers' temporaries once (the first write), not
    at every write (a sweep's store writes thousands of chunks into one folder); a store opened for
    resume has already swept its folder under its lock."""
    from nullspot.store import ChunkStore

    looked = []
    real = atomic._remove_abandoned
    monkeypatch.setattr(atomic, "_remove_abandoned", lambda c: looked.append(1) or real(c))
    for i in range(5):
        write_atomic(tmp_path / f"f{i}.txt", "x")
    assert len(looked) == 1
    looked.clear()
    store = ChunkStore(tmp_path / "s.nc", {"x": 1}, resume=False)
    store.close()
    store = ChunkStore(tmp_path / "s.nc", {"x": 1}, resume=True)  # clean_leftovers sweeps the store
    for i in range(5):
        store.save(i, {"k1": [float(i)]})
    store.close()
    assert len(looked) == 2  # the new store's first write (meta.json), the resumed store's open
    assert store.done() == set(range(5))
