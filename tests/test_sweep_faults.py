"""Sweeps under faults, with real processes: a pool worker killed with
SIGKILL mid-sweep, a second writer on the same output, an interrupt."""

import os
import signal
import threading
import time

import pytest

from h2lmi.batch.sweep import _OutputLock, run_sweep
from h2lmi.errors import ParameterError

from .test_sweep import _same, _spec

METHODS = ["riccati", "lmi", "certified"]


def _children_of(pid, marker=None):
    """PIDs of the children of ``pid`` (Linux /proc), optionally only those
    whose command line contains ``marker``."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            if ppid != pid:
                continue
            if marker is not None:
                with open(f"/proc/{d}/cmdline", "rb") as fh:
                    if marker not in fh.read():
                        continue
        except OSError:
            continue
        out.append(int(d))
    return out


def _pool_workers():
    """PIDs of this process's multiprocessing spawn workers (pool or Dask)."""
    return _children_of(os.getpid(), b"spawn_main")


def _kill_one_worker_mid_sweep(out, **sweep_options):
    """Run ``run_sweep(_spec(6, METHODS), out, **sweep_options)`` in a thread,
    SIGKILL one of its worker processes once the first rows are journalled,
    and return the run."""
    journal = out.with_name(out.name + ".journal")
    box = {}

    def run():
        box["run"] = run_sweep(_spec(6, METHODS), out, workers=2, progress=False,
                               **sweep_options)
    before = set(_pool_workers())
    th = threading.Thread(target=run)
    th.start()
    killed = None
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and th.is_alive():
        workers = [p for p in _pool_workers() if p not in before]
        if workers and journal.exists() and journal.stat().st_size:
            killed = workers[0]
            os.kill(killed, signal.SIGKILL)
            break
        time.sleep(0.05)
    th.join(timeout=400)
    assert not th.is_alive()
    assert killed is not None, "the sweep ended before a worker could be killed"
    return box["run"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.csv"
    return run_sweep(_spec(6, METHODS), out, workers=2, progress=False)


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc")
def test_killed_pool_worker_loses_nothing(tmp_path, reference):
    """SIGKILL one of two workers once the first rows are in: the lost task
    runs again in a fresh pool; the table equals an uninterrupted run row
    for row (timings aside), with no error rows."""
    run = _kill_one_worker_mid_sweep(tmp_path / "k.csv")
    assert all(r["status"] != "error" for r in run.rows)
    _same(run.rows, reference.rows)


def test_second_writer_is_refused(tmp_path):
    out = tmp_path / "w.csv"
    with _OutputLock(out):
        with pytest.raises(ParameterError, match="another sweep"):
            run_sweep(_spec(2, ["riccati"]), out, workers=1, progress=False)
    run = run_sweep(_spec(2, ["riccati"]), out, workers=1, progress=False)
    assert run.computed == 2


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc")
def test_interrupt_stops_the_workers_and_keeps_finished_rows(tmp_path):
    """KeyboardInterrupt in the main loop: no waiting for running designs,
    no worker left behind, finished rows written."""
    import h2lmi.batch.sweep as sw
    out = tmp_path / "i.csv"
    real = sw.local_results

    def interrupted(tasks, workers):
        gen = real(tasks, workers)
        yield next(gen)
        gen.close()
        raise KeyboardInterrupt
    sw.local_results = interrupted
    try:
        t0 = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            run_sweep(_spec(6, ["riccati", "certified"]), out, workers=2,
                      progress=False)
        assert time.monotonic() - t0 < 120
    finally:
        sw.local_results = real
    assert not _pool_workers()
    from h2lmi.batch.results import read_rows
    assert len(read_rows(out)) == 2


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc")
def test_killed_dask_worker_loses_nothing(tmp_path, reference):
    """The same with a real two-worker LocalCluster: SIGKILL one worker
    process once rows arrive; its nanny restarts it, Dask reruns the task,
    and the table equals the uninterrupted local run."""
    pytest.importorskip("distributed")
    run = _kill_one_worker_mid_sweep(tmp_path / "d.csv", executor="dask")
    assert all(r["status"] != "error" for r in run.rows)
    _same(run.rows, reference.rows)


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _terminal_signals():
    """In the child before exec: SIGINT as a terminal delivers it (default
    disposition, unblocked), whatever the test runner's worker process
    inherited or set: a child that inherits an ignored or blocked SIGINT
    never sees the test's Ctrl-C (two fresh-clone CI runs ended the sweep
    normally, exit 0, after both signals)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _cli_sweep(tmp_path):
    import subprocess
    import sys
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ninstances = 40\nmethods = ["riccati", "certified"]\n'
                    '[instance]\nn = 3\nfollowers = {min = 6, max = 10}\n')
    out = tmp_path / "o.csv"
    proc = subprocess.Popen([sys.executable, "-m", "h2lmi.cli", "sweep", str(spec),
                             "--out", str(out), "--workers", "2", "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            preexec_fn=_terminal_signals)
    journal = tmp_path / "o.csv.journal"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if journal.exists() and journal.stat().st_size:
            break
        time.sleep(0.05)
    return proc, out


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc")
def test_two_ctrl_c_end_the_cli_sweep_quickly(tmp_path):
    proc, out = _cli_sweep(tmp_path)
    workers = _children_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    rc = proc.wait(timeout=60)
    assert rc != 0
    time.sleep(1)
    assert not [w for w in workers if _alive(w)]
    from h2lmi.batch.results import read_rows
    assert len(read_rows(out)) >= 2          # finished rows were kept


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc")
def test_kill_9_of_the_sweep_leaves_no_workers(tmp_path):
    proc, _ = _cli_sweep(tmp_path)
    workers = [w for w in _children_of(proc.pid)]
    assert workers
    proc.kill()
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)]


def test_dask_cluster_that_cannot_start_is_one_line_exit_3(tmp_path, capsys,
                                                          monkeypatch):
    """A worker killed during LocalCluster start-up makes distributed raise
    RuntimeError('Nanny failed to start.'): one line, exit 3."""
    distributed = pytest.importorskip("distributed")
    from h2lmi.cli import main

    def broken(*a, **k):
        raise RuntimeError("Nanny failed to start.")
    monkeypatch.setattr(distributed, "LocalCluster", broken)
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ninstances = 2\nmethods = ["riccati"]\n')
    rc = main(["sweep", str(spec), "--out", str(tmp_path / "o.csv"),
               "--executor", "dask", "--workers", "1", "-q"])
    err = capsys.readouterr().err
    assert rc == 3 and "Nanny failed to start" in err
    assert len(err.strip().splitlines()) == 1


def test_dask_without_workers_ends_in_error_rows_not_a_hang(tmp_path, monkeypatch):
    """The watchdog: when the scheduler reports no worker for
    WORKERLESS_SECONDS, the remaining tasks become error rows."""
    distributed = pytest.importorskip("distributed")
    import h2lmi.batch.executors as ex
    monkeypatch.setattr(ex, "WORKERLESS_SECONDS", 0.3)
    monkeypatch.setattr(ex, "POLL_SECONDS", 0.1)
    monkeypatch.setattr(distributed.Client, "scheduler_info",
                        lambda self, **k: {"workers": {}})
    t0 = time.monotonic()
    run = run_sweep(_spec(3, ["riccati", "certified"]), tmp_path / "w.csv",
                    executor="dask", workers=1, progress=False)
    assert time.monotonic() - t0 < 120
    errors = [r for r in run.rows if r["status"] == "error"]
    assert errors and all("no Dask worker" in r["error"] for r in errors)
    # the rows that did finish are real results; a rerun computes the rest
    again = run_sweep(_spec(3, ["riccati", "certified"]), tmp_path / "w.csv",
                      executor="local", workers=1, progress=False,
                      retry_errors=True)
    assert all(r["status"] != "error" for r in again.rows)


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux /proc")
@pytest.mark.parametrize("seconds", [
    6, pytest.param(30, marks=pytest.mark.slow)])
def test_dask_workers_killed_every_second_end_without_a_hang(tmp_path, seconds):
    """Kill every Dask worker process once a second for `seconds` s (the
    review's scenario at full length is the slow variant): the sweep ends,
    every (instance, method) has exactly one row, each a result or an error
    row, and a rerun fills the error rows."""
    pytest.importorskip("distributed")
    out = tmp_path / "h.csv"
    box = {}
    spec = _spec(8, METHODS)

    def run():
        try:
            box["run"] = run_sweep(spec, out, executor="dask", workers=2,
                                   progress=False)
        except Exception as exc:         # a clear failure is allowed, a hang not
            box["error"] = exc
    before = set(_pool_workers())
    th = threading.Thread(target=run)
    th.start()
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end and th.is_alive():
        for w in [p for p in _pool_workers() if p not in before]:
            try:
                os.kill(w, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(1.0)
    th.join(timeout=300)
    assert not th.is_alive(), "the sweep hangs"
    if "error" in box:
        from h2lmi.errors import H2LMIError
        assert isinstance(box["error"], H2LMIError), box["error"]
        return
    rows = box["run"].rows
    keys = [(r["instance"], r["method"]) for r in rows]
    assert len(keys) == len(set(keys)) == 8 * len(METHODS)
    again = run_sweep(spec, out, workers=2, progress=False, retry_errors=True)
    assert all(r["status"] != "error" for r in again.rows)
