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
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .._environment import environment_key
from .._validation import positive_int
from .._version import __version__
from ..errors import (
    ParameterError,
    ProblemFileError,
    os_error_text,
)
from .executors import (
    dask_results,
    local_results,
)
from .instance import error_text, run_instance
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
                results = (local_results(tasks, workers) if executor == "local" else
                           dask_results(tasks, workers, scheduler))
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
                                   "error": "worker failed: " + error_text(exc)})
                        for m in methods]
            for r in rows:
                done[row_key(r)] = r
                journal.write(json.dumps(r) + "\n")
            journal.flush()
            computed += len(rows)
            bar.update(1)
    return computed
