"""Executors of a sweep's instances: a process pool that survives killed
workers, and dask.distributed (a LocalCluster or a running scheduler) with
every wait bounded."""

from __future__ import annotations

import multiprocessing as mp
import signal
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from .._processes import single_threaded_children
from ..errors import (
    ExecutorError,
    ParameterError,
)
from .instance import run_instance

__all__ = ["local_results", "dask_results", "POOL_ROUNDS", "WORKERLESS_SECONDS",
           "POLL_SECONDS"]


# ---------------------------------------------------------------- executors
#: Rounds of the local pool: all tasks; those lost with a crashed worker
#: again in a fresh pool; then each remaining one alone (a task that kills
#: its worker on its own is then the one that gets the error rows).
POOL_ROUNDS = 3


def _worker_init():  # pragma: no cover  (runs in the worker processes)
    """Die with the parent (Linux ``PR_SET_PDEATHSIG``): a sweep killed with
    ``kill -9`` leaves no orphaned workers behind."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


def _stop_pool(pool):
    """Shut ``pool`` down without waiting for running tasks (a Ctrl-C must
    not wait for a long design to finish)."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def local_results(tasks, workers):
    """Yield ``(task, (rows, exc))``; a worker that dies (killed, out of
    memory) loses only its tasks, which run again in a fresh pool."""

    pending = list(tasks)
    for round_ in range(POOL_ROUNDS):
        if not pending:
            return
        alone = round_ == POOL_ROUNDS - 1 and round_ > 0
        batches = [[t] for t in pending] if alone else [pending]
        lost = []
        for batch in batches:
            # spawn: no forked copies of BLAS or solver threads
            pool = ProcessPoolExecutor(max_workers=1 if alone else workers,
                                       mp_context=mp.get_context("spawn"),
                                       initializer=_worker_init)
            try:
                # the pool spawns its workers at the first submit: one BLAS
                # thread each when they share the cores (_processes)
                with single_threaded_children(workers > 1):
                    futures = {pool.submit(run_instance, *t): t for t in batch}
                for fut in as_completed(futures):
                    try:
                        result = fut.result(), None
                    except BrokenProcessPool as exc:
                        if round_ < POOL_ROUNDS - 1:
                            lost.append(futures[fut])
                            continue
                        result = None, exc
                    except Exception as exc:   # pragma: no cover
                        result = None, exc
                    yield futures[fut], result
            finally:
                _stop_pool(pool)
        pending = lost


#: A Dask sweep gives up the remaining tasks (error rows) after this long
#: without any worker.
WORKERLESS_SECONDS = 60.0


#: How often a Dask sweep checks on its workers while waiting.
POLL_SECONDS = 2.0


def dask_results(tasks, workers, scheduler):
    """Yield ``(task, (rows, exc))`` from dask.distributed. Every wait is
    bounded: a task whose workers keep dying ends as KilledWorker (Dask's
    ``allowed-failures``), and with no worker for WORKERLESS_SECONDS the
    remaining tasks end as error rows instead of a hang."""
    try:
        from distributed import Client, LocalCluster, wait
    except ImportError:
        raise ParameterError("the dask executor needs dask.distributed (pip "
                             "install distributed)") from None
    cluster = None
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise ParameterError(f"cannot reach the Dask scheduler "
                                     f"{scheduler}: {exc}") from None
        else:
            try:
                with single_threaded_children(workers > 1):
                    cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, host="127.0.0.1",
                                           dashboard_address=None)
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception as exc:   # e.g. "Nanny failed to start."
                raise ExecutorError(f"cannot start a local Dask cluster "
                                    f"({type(exc).__name__}: {exc}); try "
                                    f"--executor local") from None
            client = Client(cluster)
        with client:
            futures = [client.submit(run_instance, *t, pure=False) for t in tasks]
            where = {f.key: t for f, t in zip(futures, tasks)}
            pending = set(futures)
            last_worker = time.monotonic()
            try:
                while pending:
                    try:
                        done, pending = wait(pending, timeout=POLL_SECONDS,
                                             return_when="FIRST_COMPLETED")
                    except TimeoutError:     # nothing finished in POLL_SECONDS
                        done = set()
                    for fut in done:
                        yield where[fut.key], _result_or_error(fut)
                    if done:
                        continue
                    try:
                        alive = bool(client.scheduler_info()["workers"])
                    except Exception:  # the scheduler itself is gone
                        alive = False
                    now = time.monotonic()
                    if alive:
                        last_worker = now
                    elif now - last_worker > WORKERLESS_SECONDS:
                        exc = ExecutorError(f"no Dask worker for "
                                            f"{WORKERLESS_SECONDS:.0f} s")
                        for fut in list(pending):
                            yield where[fut.key], (None, exc)
                        pending = set()
            finally:
                client.cancel(futures)
    finally:
        if cluster is not None:
            cluster.close()


def _result_or_error(fut):
    try:
        return fut.result(), None
    except Exception as exc:  # a crashed worker: record it per row
        return None, exc
