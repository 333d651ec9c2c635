"""Batch sweeps: every (instance, method) pair of a spec, one row each.

:func:`run_sweep` generates the instances of a :class:`~h2lmi.batch.spec.SweepSpec`
where they are solved (only the spec travels), runs every method on each,
and writes one row per pair (:data:`h2lmi.batch.results.COLUMNS`). A method that
fails gives a row with ``status = "error"`` and the error text; an instance
the generator cannot draw gives such a row for every method. The sweep
itself never stops on a failing instance.

Executors
---------
``"local"``
    A process pool over the cores of this machine.
``"dask"``
    dask.distributed: a ``LocalCluster`` started for the sweep (loopback),
    or an existing scheduler (``scheduler="tcp://host:8786"``), so the same
    spec runs on a cluster unchanged (the workers need h2lmi installed).

Resuming
--------
Finished rows are appended to ``OUT.journal`` (JSON lines) as instances
complete, and the table ``OUT`` is rewritten from the old table, the journal
and the new rows when the run ends, is interrupted or fails; the journal is
then removed. Running the same spec with the same output again computes
only the missing rows. Every row carries the spec's fingerprint (which
excludes the instance count, so a sweep can be extended); a table written by
another spec is refused rather than mixed.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .._environment import environment_key
from .._processes import single_threaded_children
from .._validation import positive_int
from .._version import __version__
from ..errors import (
    ExecutorError,
    H2LMIError,
    ParameterError,
    ProblemFileError,
    os_error_text,
)
from ..methods.details import summarise_reasons
from .results import normalise, read_rows, row_key, table_format, write_rows
from .spec import SweepSpec, spec_from_dict

__all__ = ["run_sweep", "run_instance", "SweepRun", "EXECUTORS"]

#: Executors of :func:`run_sweep`.
EXECUTORS = ("local", "dask")


@dataclass(frozen=True)
class SweepRun:
    """What a call of :func:`run_sweep` did.

    Attributes
    ----------
    path : Path
        The results table.
    rows : tuple of dict
        Every row of the table (old and new), sorted by instance and method.
    computed : int
        Rows computed by this call.
    reused : int
        Rows found in the table or its journal and kept.
    seconds : float
        Wall time of this call.
    outside : int
        Rows kept from earlier runs that this spec does not ask for (an
        instance number beyond ``instances``, or a method not listed):
        finished rows are never dropped, but they are not this spec's.
    """

    path: Path
    rows: tuple
    computed: int
    reused: int
    seconds: float
    outside: int = 0

    @property
    def errors(self):
        """Rows with ``status == "error"``."""
        return tuple(r for r in self.rows if r["status"] == "error")


# ------------------------------------------------------------------ workers
def _nan_if_none(x):
    return math.nan if x is None else x


def _base_row(spec, inst):
    p = dict(inst.params)
    if spec.kind == "homogeneous":
        n = int(p.get("n", -1))
    else:
        n = max((d[0] for d in p.get("dims", [])), default=-1)
    return {"spec": spec.fingerprint, "h2lmi_version": __version__,
            "environment": environment_key(), "instance": inst.index, "kind": spec.kind,
            "family": p.get("family", ""), "followers": p.get("followers", -1),
            "leaders": p.get("leaders", -1), "n": n,
            "params": json.dumps(p, sort_keys=True)}


def _error_text(exc):
    text = " ".join(str(exc).split())
    if isinstance(exc, H2LMIError):
        return f"{type(exc).__name__}: {text}"
    return f"internal error {type(exc).__name__}: {text}"


def run_instance(spec_data, index, methods):
    """Rows of instance ``index`` for ``methods`` (what a worker runs).

    Parameters
    ----------
    spec_data : dict
        :meth:`SweepSpec.to_dict` (plain data travels to workers).
    index : int
    methods : sequence of str

    Returns
    -------
    list of dict
        One row per method, never raising for a failing design.
    """
    from ..evaluate.optimal import lower_bound
    from ..methods.registry import METHODS, design
    from ..methods.result import ratio_to_lower_bound
    from ..studies.certificates import side_certificates

    spec = spec_from_dict(spec_data)
    inst = spec.instance_at(index)
    base = _base_row(spec, inst)
    if inst.problem is None:
        return [normalise({**base, "method": m, "status": "error",
                           "error": inst.error}) for m in methods]
    try:
        lb = float(lower_bound(inst.problem))
    except H2LMIError:
        lb = math.nan
    rows, done = [], []
    for m in methods:
        row = {**base, "method": m, "lower_bound": lb}
        t0 = time.perf_counter()
        # a method that takes starting gains starts from the designs this
        # instance already has (as compare does)
        opts = METHODS[m].with_starts(spec.kind, spec.options.get(m, {}), done)
        try:
            res = design(inst.problem, m, **opts)
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as exc:  # a failing design is a row, not a crash
            row.update(status="error", error=_error_text(exc),
                       seconds=time.perf_counter() - t0)
            rows.append(normalise(row))
            continue
        done.append(res)
        data = res.design.data
        J = res.J
        row.update(status=res.status, gamma=res.gamma, J=J, h2_norm=res.h2_norm,
                   J_rel_error=res.cost.rel_error, stable=res.stable,
                   seconds=res.seconds,
                   eval_seconds=res.eval_seconds,
                   J_over_lower_bound=_nan_if_none(ratio_to_lower_bound(J, lb)),
                   gamma_over_J=(res.gamma / J if 0 < J < math.inf else math.nan),
                   solver_status=summarise_reasons(data.get("solver_statuses") or ()),
                   stop_reason=str(data.get("stop_reason") or ""))
        if spec.certificates:
            try:
                extra = side_certificates(inst.problem, res)
            except (KeyboardInterrupt, SystemExit):
                raise
            except BaseException:   # the design row stands without them
                extra = {}
            row.update(a_priori_gamma=extra.get("a_priori_gamma"),
                       a_posteriori_gamma=extra.get("a_posteriori_gamma"))
        rows.append(normalise(row))
    return rows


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
        import signal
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


def _local_results(tasks, workers):
    """Yield ``(task, (rows, exc))``; a worker that dies (killed, out of
    memory) loses only its tasks, which run again in a fresh pool."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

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


def _dask_results(tasks, workers, scheduler):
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


# -------------------------------------------------------------------- sweep
def _journal(path):
    return path.with_name(path.name + ".journal")


#: Without a terminal, a sweep reports its progress on stderr in one line
#: at most this often (a batch job's log gets lines, not a progress bar).
PROGRESS_SECONDS = 30.0


class _ProgressLines:
    """Progress for a log file: ``update(1)`` per finished instance, and at
    most every ``every`` seconds one line ``"NAME: k / n instances in m:ss,
    about m:ss left"`` on ``file`` (the same interface as a tqdm bar)."""

    def __init__(self, total, desc, file, every=None, clock=time.monotonic):
        self.total, self.desc, self.file = total, desc, file
        self.every = PROGRESS_SECONDS if every is None else every
        self.clock = clock
        self.done = 0
        self.t0 = self.last = clock()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n=1):
        self.done += n
        now = self.clock()
        if now - self.last < self.every or self.done >= self.total:
            return
        self.last = now
        spent = now - self.t0
        left = spent * (self.total - self.done) / self.done
        print(f"{self.desc}: {self.done} / {self.total} instances in "
              f"{_clock(spent)}, about {_clock(left)} left",
              file=self.file, flush=True)


def _clock(seconds):
    """``m:ss`` (``h:mm:ss`` from an hour)."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{s // 60}:{s % 60:02d}"


class _OutputLock:
    """An exclusive OS lock (``flock``) on ``OUT.lock`` for the whole run: a
    second sweep writing the same table is refused instead of overwriting
    the first one's rows. The lock dies with the process (no stale locks
    after ``kill -9``)."""

    def __init__(self, out):
        self.path = out.with_name(out.name + ".lock")
        self.fh = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover  (not POSIX: no lock)
            return self
        try:
            self.fh = open(self.path, "a+")
        except OSError as exc:
            raise ProblemFileError(f"cannot create {self.path}: "
                                   f"{os_error_text(exc)}") from None
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fh.seek(0)
            owner = self.fh.read().strip() or "another process"
            self.fh.close()
            self.fh = None
            raise ParameterError(f"another sweep ({owner}) is writing "
                                 f"{self.path.with_suffix('')}; wait for it or "
                                 f"use another --out") from None
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(f"pid {os.getpid()}\n")
        self.fh.flush()
        return self

    def __exit__(self, *exc):
        if self.fh is not None:
            # closing releases the lock; the file stays (unlinking it would
            # let two later sweeps lock two different files)
            self.fh.close()


def _load_done(path, spec):
    done = {}
    sources = []
    if path.exists():
        # a row cut by a crash is recomputed, not kept
        sources.append((path, read_rows(path, incomplete="drop")))
    jpath = _journal(path)
    if jpath.exists():
        rows = []
        try:
            with open(jpath, encoding="utf-8", errors="replace") as fh:
                for line in fh:
                    try:
                        rows.append(normalise(json.loads(line)))
                    except (ValueError, TypeError, RecursionError):
                        continue  # a line cut short by a crash, or garbage
        except OSError as exc:
            raise ProblemFileError(f"cannot read {jpath}: "
                                   f"{os_error_text(exc)}") from None
        sources.append((jpath, rows))
    for where, rows in sources:
        for r in rows:
            if r["spec"] != spec.fingerprint:
                raise ParameterError(
                    f"{where} holds results of another spec (fingerprint "
                    f"{r['spec']}, this spec {spec.fingerprint}); use another "
                    f"--out or delete the file")
            if r["h2lmi_version"] and r["h2lmi_version"] != __version__:
                raise ParameterError(
                    f"{where} holds results of h2lmi {r['h2lmi_version']}, this "
                    f"is {__version__}: rows of two versions are not mixed; use "
                    f"another --out or delete the file")
            done[row_key(r)] = r
    return done


def _note_environments(out, rows):
    """One line on stderr when rows being resumed were computed under another
    numerical environment (another BLAS core type or package version): they
    are kept, each with its own ``environment``; the sweep goes on."""
    here = environment_key()
    other = sorted({r.get("environment") for r in rows} - {here, "", None})
    if other:
        print(f"h2lmi sweep: {out} holds rows computed under another numerical "
              f"environment ({other[0]}; here: {here}); each row keeps its own",
              file=sys.stderr)


def run_sweep(spec, out, *, executor="local", workers=None, scheduler=None,
              progress=None, limit=None, retry_errors=False):
    """Run (or resume) a sweep and write its table.

    Parameters
    ----------
    spec : SweepSpec or dict
    out : str or Path
        ``.csv`` or ``.parquet`` (needs pyarrow).
    executor : {"local", "dask"}
    workers : int, optional
        Processes (default: the number of cores); for ``"dask"`` the workers
        of the ``LocalCluster`` (ignored with ``scheduler``).
    scheduler : str, optional
        Address of a running Dask scheduler.
    progress : bool, optional
        ``True``: a tqdm progress bar on stderr; ``False``: nothing; default:
        the bar when stderr is a terminal, otherwise a line on stderr at
        most every :data:`PROGRESS_SECONDS` (instances done, time spent,
        an estimate of the time left), for the logs of batch jobs.
    limit : int, optional
        Run at most this many instances now (the rest on a later call).
    retry_errors : bool
        Recompute the rows of earlier runs whose status is ``"error"``
        (after a fix, say); by default every finished row is kept.

    Returns
    -------
    SweepRun

    Raises
    ------
    ParameterError
        Bad executor, output name or worker count; a table of another spec.

    Notes
    -----
    Workers are spawned processes: a script that calls this needs the
    ``if __name__ == "__main__":`` guard (a notebook or the command line do
    not).

    Examples
    --------
    >>> import os, tempfile, h2lmi
    >>> spec = {"sweep": {"name": "tiny", "seed": 1, "instances": 2,
    ...                   "methods": ["riccati"]},
    ...         "instance": {"n": 2, "followers": 4}}
    >>> out = os.path.join(tempfile.mkdtemp(), "rows.csv")
    >>> run = h2lmi.run_sweep(spec, out, workers=1, progress=False)
    >>> run.computed, run.reused
    (2, 0)
    >>> h2lmi.run_sweep(spec, out, workers=1, progress=False).reused   # resumed
    2
    """
    t_start = time.perf_counter()
    spec, workers, limit = _checked_run(spec, executor, workers, scheduler, limit)
    out = Path(out)
    table_format(out)
    with _OutputLock(out):
        done = _load_done(out, spec)
        _note_environments(out, done.values())
        if retry_errors:
            done = {k: r for k, r in done.items() if r["status"] != "error"}
        reused = len(done)
        tasks = _missing_tasks(spec, done, limit)
        computed = 0
        order = {m: k for k, m in enumerate(spec.methods)}
        try:
            if tasks:
                results = (_local_results(tasks, workers) if executor == "local" else
                           _dask_results(tasks, workers, scheduler))
                computed = _collect(spec, out, results, done,
                                    _progress_bar(spec, len(tasks), progress))
        finally:
            ordered = sorted(done.values(), key=lambda r: (r["instance"],
                                                           order.get(r["method"], 99)))
            write_rows(out, ordered)
            if _journal(out).exists():
                _journal(out).unlink()
        wanted = set(spec.methods)
        outside = sum(1 for r in ordered if r["instance"] >= spec.instances
                      or r["method"] not in wanted)
        return SweepRun(out, tuple(ordered), computed, reused,
                        time.perf_counter() - t_start, outside)


def _checked_run(spec, executor, workers, scheduler, limit):
    """``(spec, workers, limit)`` of a :func:`run_sweep` call, validated."""
    if isinstance(spec, dict):
        spec = spec_from_dict(spec)
    if not isinstance(spec, SweepSpec):
        raise ParameterError("spec must be a SweepSpec or a spec dict")
    if executor not in EXECUTORS:
        raise ParameterError(f"unknown executor {executor!r} (choose from "
                             f"{', '.join(EXECUTORS)})")
    if scheduler and executor != "dask":
        raise ParameterError("--scheduler needs --executor dask")
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers must be a positive integer, got {workers!r}")
    if limit is not None:
        limit = positive_int("limit", limit)
    return spec, workers, limit


def _missing_tasks(spec, done, limit):
    """``(spec dict, instance, methods)`` for the instances with rows still
    missing, at most ``limit`` of them."""
    tasks, spec_dict = [], spec.to_dict()
    for i in range(spec.instances):
        if limit is not None and len(tasks) >= limit:
            break
        missing = [m for m in spec.methods if (i, m) not in done]
        if missing:
            tasks.append((spec_dict, i, missing))
    return tasks


def _progress_bar(spec, total, progress):
    """A tqdm bar (``progress`` true, or unset on a terminal), lines on
    stderr (unset, not a terminal) or nothing (``progress=False``)."""
    if progress is None and not sys.stderr.isatty():
        return _ProgressLines(total, spec.name, sys.stderr)
    from tqdm.auto import tqdm
    return tqdm(total=total, unit="instance", disable=progress is False,
                file=sys.stderr, desc=spec.name)


def _collect(spec, out, results, done, bar):
    """Journal each instance's rows as they arrive (error rows for a worker
    that failed) into ``done``; returns the number of rows computed."""
    computed = 0
    with bar, open(_journal(out), "a") as journal:
        for (_, i, methods), (rows, exc) in results:
            if rows is None:
                rows = [normalise({"spec": spec.fingerprint, "instance": i,
                                   "method": m, "kind": spec.kind,
                                   "status": "error",
                                   "error": "worker failed: " + _error_text(exc)})
                        for m in methods]
            for r in rows:
                done[row_key(r)] = r
                journal.write(json.dumps(r) + "\n")
            journal.flush()
            computed += len(rows)
            bar.update(1)
    return computed
