"""Executors: local processes or a Dask cluster behind one interface.

Both are a ``concurrent.futures.Executor``: ``ProcessPoolExecutor`` locally,
``dask.distributed.Client(...).get_executor(pure=False)`` on a cluster
(the Dask distributed API). The driver code (seatrial.run.driver) is the same for both.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import ParamSpec, TypeVar

__all__ = ["BLAS_THREAD_VARS", "DASK", "DEFAULT_EXECUTOR", "EXECUTORS", "LOCAL", "LOCAL_CLUSTER_CONFIG", "LocalPool",
           "PRELOAD", "SAFE_PATH_VARS", "SERIAL", "SerialExecutor", "WATCH_INTERVAL_S", "default_workers",
           "executor_slots", "import_stages", "make_executor", "watch_driver"]

_P = ParamSpec("_P")
_T = TypeVar("_T")

# The executors of `seatrial run --executor`: local processes, a Dask cluster, the calling
# process (debugging, tiny archives).
LOCAL, DASK, SERIAL = "local", "dask", "serial"
EXECUTORS = (LOCAL, DASK, SERIAL)
DEFAULT_EXECUTOR = LOCAL
PRELOAD = ["seatrial.run.worker", "seatrial.ingest", "seatrial.detect", "seatrial.identify",
           "seatrial.criterion", "seatrial.gaps", "seatrial.report.trace_data"]


class SerialExecutor(Executor):
    """Runs tasks in the calling process (debugging, tiny archives, tests of the driver)."""

    def submit(self, fn: Callable[_P, _T], /, *args: _P.args, **kwargs: _P.kwargs) -> Future[_T]:
        fut: Future[_T] = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # propagated through the future like a real pool
            fut.set_exception(exc)
        return fut


BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
# Python's safe-path mode (3.11+, `python -P`): the working directory (or the script's folder)
# is not put in front of sys.path. The fork server starts as `python -c ...`, which puts ''
# (the working directory) first: a folder `seatrial/` there (a checkout's parent, another
# project's package) was imported by its preload instead of the installed package, and every
# worker forked from it failed (BrokenProcessPool). Dask's nanny starts its workers the same way.
SAFE_PATH_VARS = {"PYTHONSAFEPATH": "1"}


@contextlib.contextmanager
def _worker_environment():
    """The environment the workers start in, set while the pool spawns them (its fork server
    and every worker inherit it): one BLAS thread (workers are one process per core: a
    multi-threaded BLAS inside each only competes for the same cores, measured 2x slower gap
    fits under load; the variables must be set before a worker imports numpy, and Dask's
    nanny sets the same ones for its workers) and Python's safe-path mode (SAFE_PATH_VARS)."""
    keys = BLAS_THREAD_VARS + tuple(SAFE_PATH_VARS)
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in BLAS_THREAD_VARS})
    os.environ.update(SAFE_PATH_VARS)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


WATCH_INTERVAL_S = 1.0  # how often a worker checks that its driver is still there


def _proc_state(pid: int) -> str | None:
    """The state letter of ``pid`` from /proc (None when the process is gone or /proc is
    not there)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read().decode(errors="replace")
    except OSError:
        return None
    return stat[stat.rindex(")") + 2:].split()[0]


def _gone(pid: int) -> bool:
    if os.path.isdir("/proc"):
        return _proc_state(pid) in (None, "Z", "X")  # a zombie driver is dead too
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _die_with_parent() -> None:
    """Linux: ask the kernel to SIGKILL this process when its parent exits
    (prctl(PR_SET_PDEATHSIG), man 2 prctl). The parent of a forkserver worker is the fork
    server, which exits when the driver's end of its pipe closes, i.e. when the driver dies."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _watch_driver(driver_pid: int, parent_pid: int) -> None:
    while True:
        time.sleep(WATCH_INTERVAL_S)
        if os.getppid() != parent_pid or _gone(driver_pid):
            os._exit(1)


def _worker_init(driver_pid: int) -> None:
    """Initializer of every local worker: when the driver dies (SIGKILL, OOM killer, crash),
    its workers go too instead of living on as orphans that hold memory and the driver's
    output pipe. Two guards: the kernel's parent-death signal, and a daemon thread that
    polls the parent and the driver (covers a parent that died before prctl ran, and
    platforms without prctl)."""
    parent = os.getppid()
    _die_with_parent()
    if os.getppid() != parent or _gone(driver_pid):
        os._exit(1)
    threading.Thread(target=_watch_driver, args=(driver_pid, parent), daemon=True,
                     name="seatrial-driver-watch").start()


def _stop_workers(ex: ProcessPoolExecutor) -> None:
    """Cancel the queued tasks and kill the worker processes of ``ex`` now."""
    procs = list((getattr(ex, "_processes", None) or {}).values())  # CPython keeps them here
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.kill()
        except (OSError, ValueError, AttributeError):
            pass
    for p in procs:
        try:
            p.join(timeout=5)
        except (OSError, ValueError, AssertionError):
            pass


class LocalPool(Executor):
    """The local executor: a ``ProcessPoolExecutor`` on the fork server, which can be rebuilt
    after a worker died (``rebuild``: a ``BrokenProcessPool`` fails every task of the pool;
    the driver retries the lost tasks on the new one, ``driver._retry_lost``)."""

    def __init__(self, workers: int):
        self._max_workers = workers
        self.rebuilds = 0
        self._pool = self._start()

    def _start(self) -> ProcessPoolExecutor:
        ctx = multiprocessing.get_context("forkserver")
        # import the heavy stage modules once in the fork server, not in every worker
        ctx.set_forkserver_preload(PRELOAD)
        # The pool starts its fork server and workers at the first submit, not in its
        # constructor: the submits must be inside the block, or the fork server (whose
        # environment every worker inherits) imports numpy with one BLAS thread per core
        # (measured: gap fits 2.1x slower, 13.6 vs 6.4 worker-s for 200 trials).
        with _worker_environment():
            pool = ProcessPoolExecutor(max_workers=self._max_workers, mp_context=ctx, initializer=_worker_init,
                                       initargs=(os.getpid(),))
            try:
                for f in [pool.submit(import_stages) for _ in range(self._max_workers)]:
                    f.result()
            except BaseException:
                _stop_workers(pool)
                raise
        return pool

    def submit(self, fn, /, *args, **kwargs):
        return self._pool.submit(fn, *args, **kwargs)

    def rebuild(self) -> None:
        """A new pool of fresh workers instead of the broken one (its workers killed)."""
        _stop_workers(self._pool)
        self._pool = self._start()
        self.rebuilds += 1

    def stop(self) -> None:
        """Cancel the queued tasks and kill the workers now (the driver is failing or stopping)."""
        _stop_workers(self._pool)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


def watch_driver(driver_pid: int) -> int:
    """Start the watchdog of ``_worker_init`` in this (Dask) worker: it exits when the driver,
    its parent, is gone, so a SIGKILLed driver's workers do not hold its output pipes (run
    through ``client.run`` on a LocalCluster's workers). Returns the worker's pid."""
    if not any(t.name == "seatrial-driver-watch" for t in threading.enumerate()):
        threading.Thread(target=_watch_driver, args=(driver_pid, os.getppid()), daemon=True,
                         name="seatrial-driver-watch").start()
    return os.getpid()


def import_stages() -> int:
    """Import the stage modules (``PRELOAD``) in this worker; returns its pid. Run on every
    worker when the executor starts (a Dask worker is a fresh interpreter, a local worker
    forks from the fork server that imports them), so the start-up of the workers, a few
    seconds of imports each, happens in parallel before the first task and not inside the
    trial phase, whatever the cluster (LocalCluster or ``--scheduler``)."""
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    return os.getpid()


def default_workers() -> int:
    """The default worker count: the machine's cores, at most 8."""
    return max(1, min(os.cpu_count() or 1, 8))


@contextlib.contextmanager
def make_executor(kind: str = DEFAULT_EXECUTOR, workers: int | None = None,
                  scheduler: str | None = None) -> Iterator[Executor]:
    """Yield an executor of ``kind`` (one of ``EXECUTORS``).

    'dask' without ``scheduler`` starts a LocalCluster of ``workers`` processes;
    with ``scheduler`` ('tcp://host:8786') it connects to a running cluster.
    """
    workers = workers or default_workers()
    if kind == SERIAL:
        yield SerialExecutor()
    elif kind == LOCAL:
        ex = None
        try:
            ex = LocalPool(workers)
            yield ex
        except BaseException:
            # the driver is failing or was told to stop (SIGTERM): do not wait for the
            # batches in flight, their output is temporary files the next run deletes
            if ex is not None:
                ex.stop()
            raise
        else:
            ex.shutdown(wait=True)
    elif kind == DASK:
        from seatrial.common.resources import import_extra

        distributed = import_extra("dask.distributed", "dask", "--executor dask")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster
        # distributed logs its start-up at INFO on its own loggers; under the CLI's logging (a
        # handler on the root logger) those records reached stderr even with -q. Its level
        # follows seatrial's, never below WARNING, while the executor lives.
        dlog = logging.getLogger("distributed")
        saved_level = dlog.level
        dlog.setLevel(max(logging.WARNING, logging.getLogger("seatrial").getEffectiveLevel()))
        try:
            with _dask_executor(Client, LocalCluster, workers, scheduler) as dex:
                yield dex
        finally:
            dlog.setLevel(saved_level)
    else:
        raise ValueError(f"Parameter `executor`: '{kind}' is not one of {EXECUTORS}")


# The Dask configuration of the LocalCluster a run starts (`--executor dask` without
# `--scheduler`; a cluster started elsewhere keeps its own). Dask's defaults suit interactive
# clusters of many short tasks; a run's tasks are trial batches and vessel jobs of a second
# or more, on as many workers as cores, and the scheduler, the nannies and the client live in
# the driver, which is also the single DuckDB writer: every CPU-second they spend is taken
# from the workers. ARCHITECTURE.md "Executors and scale" has the measurements:
#   MALLOC_TRIM_THRESHOLD_ unset: the nanny sets 65536 before spawning a worker, which also
#     fixes glibc's mmap threshold, so every large array is mapped, faulted in and returned
#     to the system again;
#   the worker's statistical profiler (a stack sample of every thread each 10 ms) off;
#   the event-loop health tick every 500 ms instead of 20 ms, the nannies' memory check and
#     the system monitor (for the dashboard, which a run does not start) less often;
#   no work stealing: the driver keeps at most two tasks per worker in flight, there is
#     nothing queued to steal.
# With direct_to_workers the client fetches a result from its worker, not through the
# scheduler (both in the driver: the bytes crossed its event loop twice).
LOCAL_CLUSTER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.worker.memory.monitor-interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.scheduler.work-stealing": False,
    # a task whose worker died fails at once with KilledWorker (the nanny restarts the dead
    # worker): the driver runs it again alone, so a bystander that shared the dead worker is
    # not blamed, and rejects it if it dies alone too (issue #26 class 6)
    "distributed.scheduler.allowed-failures": 0,
}


@contextlib.contextmanager
def _dask_executor(Client, LocalCluster, workers: int, scheduler: str | None) -> Iterator[Executor]:
    """A Dask client's executor: on the cluster at ``scheduler``, else on a LocalCluster of
    ``workers`` single-threaded worker processes (closed on the way out); every worker has
    imported the stages before the first task (``import_stages``)."""
    if scheduler:
        client = Client(scheduler)
        try:
            client.run(import_stages)
            yield client.get_executor(pure=False)
        finally:
            client.close()
    else:
        import dask

        with dask.config.set(LOCAL_CLUSTER_CONFIG), _worker_environment(), \
                LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                             dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
                Client(cluster, direct_to_workers=True) as client:
            client.run(import_stages)
            client.run(watch_driver, os.getpid())
            try:
                yield client.get_executor(pure=False)
            except BaseException:
                # stopping (SIGTERM) or failing: kill the workers now, do not wait for the
                # tasks they run (a graceful close waits for them)
                _kill_dask_workers(client)
                raise


def _kill_dask_workers(client) -> None:
    """SIGKILL the processes of a LocalCluster's workers (their pids from ``client.run``)."""
    try:
        pids = client.run(os.getpid, wait=True, on_error="ignore")
    except Exception:  # noqa: BLE001 - the cluster may be half gone already
        return
    for pid in set((pids or {}).values()):
        if isinstance(pid, int) and pid != os.getpid():
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def executor_slots(ex: Executor, requested: int | None = None) -> int:
    """How many tasks ``ex`` runs at once: a Dask client's worker threads (a cluster started
    elsewhere, ``--scheduler``, has as many as its workers say, whatever ``--workers`` was),
    a process pool's workers, 1 for the serial executor. The driver sizes its batches and
    the tasks it keeps in flight from it."""
    client = getattr(ex, "_client", None)  # distributed.cfexecutor.ClientExecutor
    if client is not None:
        n = sum(client.nthreads().values())
        return n or requested or 1
    if isinstance(ex, SerialExecutor):
        return 1
    return getattr(ex, "_max_workers", None) or requested or default_workers()
