"""The BLAS thread count of spawned workers (h2lmi._processes)."""

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

from h2lmi._processes import THREAD_VARIABLES, single_threaded_children


def _thread_variables():
    return {k: os.environ.get(k) for k in THREAD_VARIABLES}


def test_spawned_workers_get_one_blas_thread_and_the_parent_keeps_its_own(
        monkeypatch):
    for k in THREAD_VARIABLES:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")         # the user's choice stays
    pool = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"))
    with pool:
        with single_threaded_children():
            future = pool.submit(_thread_variables)
        assert _thread_variables() == {"OPENBLAS_NUM_THREADS": None,
                                       "OMP_NUM_THREADS": None,
                                       "MKL_NUM_THREADS": "3"}
        assert future.result() == {"OPENBLAS_NUM_THREADS": "1",
                                   "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "3"}


def test_inactive_changes_nothing(monkeypatch):
    for k in THREAD_VARIABLES:
        monkeypatch.delenv(k, raising=False)
    with single_threaded_children(active=False):
        assert set(_thread_variables().values()) == {None}
    assert set(_thread_variables().values()) == {None}
