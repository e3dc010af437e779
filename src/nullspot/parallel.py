"""Run independent tasks serially, on a local process pool (default) or a dask.distributed cluster.

Studies split their work into picklable tasks (a top-level function and its arguments) and hand
them here. ``scheduler=None`` uses a local process pool sized to the machine, or runs serially
when the work is small; ``scheduler="tcp://host:port"`` sends the same tasks to an existing
dask.distributed scheduler. Results come back in task order; ``on_result`` sees each one as it
finishes (used to append finished points to an output store).
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

from .errors import NullspotError


class SchedulerError(NullspotError, ConnectionError):
    """The dask scheduler could not be reached or failed."""


def _init_worker(parent_pid: int, blas_threads: int) -> None:
    """Pool-worker initializer: :func:`_die_with_parent`, then :func:`limit_blas_threads`."""
    _die_with_parent(parent_pid)
    limit_blas_threads(blas_threads)


#: Environment variables that set a BLAS's thread count; the first one the user set wins (see limit_blas_threads).
_BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas_threads(n: int) -> None:
    """``n`` threads for the BLAS in this process, or the count the user chose in the environment
    (:data:`_BLAS_ENV`, the first one set). The command line takes one (``nullspot.cli.main``), a
    pool worker the machine's CPUs shared among the workers.

    OpenBLAS starts one thread per CPU for each matrix product above a small size, and its waiting
    threads spin. The solver's products are small to medium, so on few cores the threads only
    compete: on 2 cores the data of all figures took 7.1 s CPU (6.1 s wall) with OpenBLAS's 2
    threads against 2.2 s with one (the series products ``_series.moment_table``/``series_sum``
    10–15× slower), ``nullspot operating-points`` 0.46 s CPU against 0.28 s, ``nullspot map``
    1.9 s wall against 1.5 s. The environment covers libraries loaded later (numpy, on its first
    import, or scipy's own copy); ``threadpoolctl`` sets the ones already loaded, which read the
    environment only when they loaded.
    """
    chosen = next((os.environ[v].strip() for v in _BLAS_ENV if os.environ.get(v, "").strip()), "")
    n = int(chosen) if chosen.isdigit() and int(chosen) > 0 else max(1, int(n))
    for v in _BLAS_ENV:
        os.environ.setdefault(v, str(n))
    if "numpy" in sys.modules or "scipy" in sys.modules:  # a BLAS may be loaded already
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=n, user_api="blas")


def _die_with_parent(parent_pid: int) -> None:
    """The pool worker is killed when its parent dies
    (``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux), so a killed run leaves no orphans. With the
    forkserver start method the parent is the fork server, which exits when the run dies."""
    import signal

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    from .atomic import process_alive

    if not process_alive(parent_pid):  # the run died before the signal was armed (the parent may be a forkserver)
        os._exit(1)


def default_workers() -> int:
    """Worker processes for the local pool: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def run_tasks(
    func: Callable[[Any], Any],
    tasks: Sequence[Any],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    desc: str = "tasks",
    on_result: Callable[[int, Any], None] | None = None,
    serial_below: int = 2,
) -> list[Any]:
    """``[func(t) for t in tasks]`` on the chosen executor, in task order."""
    n = len(tasks)
    results: list[Any] = [None] * n
    if n == 0:
        return results
    client = _connect(scheduler) if scheduler else None
    bar = None

    def done(i: int, r: Any) -> None:
        results[i] = r
        if on_result is not None:
            on_result(i, r)
        if bar is not None:
            bar.update(1)

    try:
        if client is not None:
            bar = _progress(n, desc) if progress else None
            _run_dask(client, func, tasks, done)
        else:
            w = min(workers or default_workers(), n)
            if w <= 1 or n < serial_below:
                bar = _progress(n, desc) if progress else None
                for i, t in enumerate(tasks):
                    done(i, func(t))
            else:
                from concurrent.futures import ProcessPoolExecutor, as_completed

                pool = ProcessPoolExecutor(max_workers=w, mp_context=_pool_context(), initializer=_init_worker,
                                           initargs=(os.getpid(), default_workers() // w))
                try:
                    futures = {pool.submit(func, t): i for i, t in enumerate(tasks)}
                    # the bar only now: its monitor thread, alive when the pool chose its start method, would
                    # have turned fork (workers inherit this process's imports) into forkserver (they redo them)
                    bar = _progress(n, desc) if progress else None
                    for fut in as_completed(futures):
                        done(futures[fut], fut.result())
                except BaseException:  # an error or Ctrl-C: drop the queued tasks, do not wait for them
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
                pool.shutdown()
    finally:
        if bar is not None:
            bar.close()
    return results


#: modules whose native state (mesher/solver threads and locks) does not survive a fork
_FORK_UNSAFE_MODULES = ("netgen", "ngsolve")


def _pool_context():
    """The start method of the local pool: fork (fast, the default on Linux) unless forking is
    unsafe in this process — other threads are running, or a native library that keeps threads
    and locks (NGSolve/Netgen) is loaded: a forked child then hangs at its first mesh. Then
    forkserver: children fork from a clean single-threaded server process."""
    import multiprocessing as mp

    if sys.platform == "win32" or "fork" not in mp.get_all_start_methods():
        return None
    if threading.active_count() > 1 or any(m in sys.modules for m in _FORK_UNSAFE_MODULES):
        return mp.get_context("forkserver")
    return mp.get_context("fork")


def _progress(total: int, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="task", leave=False)


def _connect(address: str):
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise SchedulerError(f"dask.distributed is not installed ({exc})") from None
    try:
        return Client(address, timeout="5s")
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"cannot reach the dask scheduler at {address} ({exc})") from None
    except ValueError as exc:
        raise SchedulerError(f"invalid dask scheduler address {address!r}: {exc}") from None


def _run_dask(client, func, tasks, done) -> None:
    from dask.distributed import as_completed as dask_completed

    try:
        futures = client.map(func, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures):
            done(index[fut.key], client.gather(fut))
    finally:
        client.close()
