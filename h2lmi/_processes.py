"""Worker processes that share this machine's cores.

Two two-threaded OpenBLAS processes on two cores are slower than two
one-threaded ones, with the same results to the bit: each worker starts on
one BLAS thread (benchmarks/README.md, "Sweep throughput" and "The paper's
figures").
"""

from __future__ import annotations

import contextlib
import os

__all__ = ["THREAD_VARIABLES", "single_threaded_children"]

#: The environment variables that set the thread counts of the BLAS and
#: OpenMP runtimes a spawned process loads.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_children(active=True):
    """Processes spawned inside the block start with one BLAS thread (when
    ``active``); the parent's environment is restored afterwards (its own
    BLAS is already loaded: unaffected). A variable the user has set is
    left as it is."""
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    if active:
        os.environ.update({k: "1" for k, v in saved.items() if v is None})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
