"""Safe output: every file nullspot writes appears whole or not at all, and never through a symlink.

One home for three ideas every writer shares:

* :func:`atomic_output` / :func:`write_atomic` — a temporary file is created *exclusively*
  (``O_CREAT | O_EXCL | O_NOFOLLOW``, an unpredictable name ``.NAME.<pid>-<random>.nstmp.SUFFIX``) in the
  destination's folder, written, fsynced, given the user's normal file mode (``0o666 & ~umask``,
  not mkstemp's 0600) and renamed over the destination (the rename replaces a planted symlink
  instead of following it); the folder is fsynced so the rename survives a crash. The first
  write of a process into a folder removes the temporaries dead writers left there. Any
  ``OSError`` (full disk, read-only folder, …) or ``RuntimeError`` (netCDF's HDF errors) becomes
  one :class:`OutputError` naming the option and the path; the temporary file is removed and the
  destination untouched.
* :func:`folder_lock` — a run folder (or a sweep's partial store) is locked while a run writes it;
  a second writer gets :class:`FolderLockedError` naming the holder's pid. The lock is an
  ``flock`` on ``FOLDER/.nullspot.lock``, released by the kernel when the holder dies (kill -9
  included), so a stale lock never blocks a resume. :func:`file_lock` is the lock itself, also
  in a waiting form (a cache entry another process is computing).
* :func:`clean_leftovers` — temporary files a killed writer left behind in a folder (called
  under the folder's lock at the start of the next run).
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from .errors import NullspotError

__all__ = ["FolderLockedError", "LOCK_NAME", "OutputError", "TEMP_SUFFIX", "atomic_output", "clean_leftovers", "process_alive",
           "file_lock", "folder_lock", "write_atomic", "write_with"]

#: Suffix of every temporary file the writers create (what :func:`clean_leftovers` removes).
TEMP_SUFFIX = ".nstmp"

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


class OutputError(NullspotError, OSError):
    """An output file cannot be written (nothing was written, no temporary file is left)."""


class FolderLockedError(OutputError):
    """Another nullspot run is writing the same folder."""


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a normally created file gets: ``0o666`` minus the process umask."""
    return 0o666 & ~_umask()


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return " ".join(str(exc).split()) or type(exc).__name__


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (another user's live process counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _abandoned(p: Path) -> bool:
    """A temporary no live writer owns: a symlink, an old-style ``.NAME.tmp``, or a
    ``.NAME.<pid>-<random>.nstmp*`` whose writer (pid) is gone."""
    if p.is_symlink():
        return True
    name = p.name
    if TEMP_SUFFIX not in name:
        return name.startswith(".") and name.endswith(".tmp")
    pid = name[:name.index(TEMP_SUFFIX)].rsplit(".", 1)[-1].split("-", 1)[0]
    return not pid.isdigit() or not process_alive(int(pid))


#: Folders whose dead writers' temporaries this process has removed (:func:`_clean_stale`).
_swept: set[str] = set()


def _remove_abandoned(candidates) -> list[Path]:
    """Unlink the files (or links) among ``candidates`` that no live writer owns (:func:`_abandoned`)."""
    removed = []
    for p in candidates:
        if (p.is_symlink() or p.is_file()) and _abandoned(p):
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed


def _clean_stale(folder: Path) -> None:
    """Remove, once per folder and process, the temporaries (``.*.nstmp*``) that writers which
    died (kill -9 mid-write) left in ``folder``: each temporary's name carries its writer's pid,
    and only those of dead writers are removed (no lock on the file itself: HDF5 locks the files
    it writes). Later writes into the folder do not look again (a folder of many chunk files is
    not listed once per chunk)."""
    key = os.path.abspath(folder)
    if key in _swept:
        return
    _swept.add(key)
    _remove_abandoned(folder.glob(f".*{TEMP_SUFFIX}*"))


def _create_temp(path: Path) -> tuple[int, Path]:
    """An exclusively created, never-followed temporary file beside ``path`` (fd, path)."""
    import secrets

    for _ in range(100):
        # the destination's suffix is kept last, for writers that choose a format by it (matplotlib)
        tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}{TEMP_SUFFIX}{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o600)
        except FileExistsError:
            continue
        return fd, tmp
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(path))  # pragma: no cover


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):  # durable rename where the OS allows it
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, *, option: str = "--out") -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write; on a clean exit it becomes ``path``.

    For writers that need a file name (matplotlib, netCDF, ``shutil.copyfile``). The temporary
    file already exists (created exclusively, mode 0600 while it is written); the writer may
    overwrite it. ``option`` names the path in the error message (e.g. ``--png``).
    """
    path = Path(path)
    folder = path.parent
    try:
        _clean_stale(folder)
        fd, tmp = _create_temp(path)
    except OSError as exc:
        raise OutputError(f"{option} {path}: cannot write in {folder} ({_reason(exc)})") from None
    os.close(fd)
    try:
        yield tmp
        # the writer may have replaced the file: refuse a symlink, then sync what is there
        sfd = os.open(tmp, os.O_RDONLY | _NOFOLLOW | _CLOEXEC)
        try:
            os.fsync(sfd)
            os.fchmod(sfd, file_mode())
        finally:
            os.close(sfd)
        os.replace(tmp, path)
    except (OSError, RuntimeError) as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise OutputError(f"{option} {path}: write failed ({_reason(exc)}); nothing was written") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_folder(folder)


def write_atomic(path: str | os.PathLike, data: bytes | str, *, option: str = "--out") -> Path:
    """Write ``data`` (bytes, or text as UTF-8) to ``path`` atomically; returns ``path``."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    path = Path(path)
    with atomic_output(path, option=option) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC | _NOFOLLOW | _CLOEXEC)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
    return path


def write_with(path: str | os.PathLike, writer: Callable[[Path], object], *, option: str = "--out") -> Path:
    """``writer(tmp)`` into a temporary file, then rename it to ``path`` (see :func:`atomic_output`)."""
    path = Path(path)
    with atomic_output(path, option=option) as tmp:
        writer(tmp)
    return path


def clean_leftovers(folder: str | os.PathLike, *, recursive: bool = True) -> list[Path]:
    """Remove the temporary files (``.*.nstmp*`` of dead writers, and the ``.NAME.tmp`` of older
    versions) killed writers left in ``folder``; called while holding the folder's :func:`folder_lock`."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    pattern = "**/.*" if recursive else ".*"
    removed = _remove_abandoned(p for p in folder.glob(pattern) if TEMP_SUFFIX in p.name or p.name.endswith(".tmp"))
    _swept.add(os.path.abspath(folder))  # the writes into it need not look again
    return removed


LOCK_NAME = ".nullspot.lock"


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike, *, what: str = "run folder") -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` (created if needed) while the block runs.

    A second holder gets :class:`FolderLockedError` naming the first one's pid (see :func:`file_lock`).
    """
    folder = Path(folder)
    with file_lock(folder / LOCK_NAME, what=f"the {what} {folder}"):
        yield folder


@contextlib.contextmanager
def file_lock(lock_path: str | os.PathLike, *, what: str, wait: bool = False) -> Iterator[Path]:
    """Hold an exclusive ``flock`` on the file ``lock_path`` (its folder created if needed) while the block runs.

    The one lock every writer shares. ``wait=False``: a second holder gets :class:`FolderLockedError`
    naming ``what`` and the first one's pid; ``wait=True``: it waits for the first to finish (a
    cache entry another process is computing). The lock file is opened without following
    symlinks and removed on release; the kernel releases the lock when the holder exits, so the
    file a killed holder leaves behind blocks nothing.
    """
    import fcntl

    lock_path = Path(lock_path)
    while True:
        try:
            lock_path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC, file_mode())
        except OSError as exc:
            raise OutputError(f"cannot lock {what} ({_reason(exc)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "unknown"
            except OSError:
                holder = "unknown"
            os.close(fd)
            raise FolderLockedError(f"{what} is being written by another nullspot run (pid {holder}); "
                                    "wait for it to finish or stop it") from None
        try:  # the file we locked must still be the lock file (its previous holder removes it)
            same = os.fstat(fd).st_ino == os.stat(lock_path, follow_symlinks=False).st_ino
        except OSError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield lock_path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)  # removed while still held: the folder holds only the writers' files
        os.close(fd)
