"""The BLAS and OpenMP thread pools of worker processes: one thread in each.

The workers are as many as the cores, and OpenBLAS's default of a thread per core in each
(numpy's linear algebra, scipy's) made 15 workers on a 16-core GPU host prepare 1,000 cached
objects in 33.5 s, not 2.3 s (H200 host, 2026-12-22). A value the user set is kept.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

ONE_THREAD_EACH = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def one_thread_each() -> Iterator[None]:
    """Processes spawned inside start with one BLAS and OpenMP thread (``ONE_THREAD_EACH``);
    this process's environment is as before afterwards."""
    added = [name for name in ONE_THREAD_EACH if name not in os.environ]
    os.environ.update(dict.fromkeys(added, "1"))
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def worker_threads() -> dict[str, str]:
    """The thread counts the workers start with: the environment's where it sets one, else 1."""
    return {name: os.environ.get(name, "1") for name in ONE_THREAD_EACH}
