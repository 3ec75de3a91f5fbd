"""Module-level functions a spawned ``SoloWorker`` can import, for its tests."""

from __future__ import annotations

import os
import signal

_whereabouts = []


def keep(whereabouts) -> None:
    """The solo process's initializer: keeps its whereabouts."""
    whereabouts.claim()
    _whereabouts.append(whereabouts)


def work(what: str, stage: str = "plan", bar: bool = False):
    """Returns the process id (``child``: its child's), raises, hangs in a planner (``hang``) or
    dies of ``what`` in ``stage``; with ``bar``, after a hidden progress bar (as a worker's
    object build makes)."""
    if bar:
        from eval.progress import progress

        list(progress(range(2), desc="objects", unit="obj", enabled=False))
    where = _whereabouts[0]
    where.task(0)
    where.trial(0)
    where.enter(stage)
    if what == "raise":
        raise KeyError("a bug in the task")
    if what == "child":  # a process of its own, as CoACD's decomposition starts
        from mjcf.child import in_child

        return in_child(os.getpid, (), 30, "a child")
    if what == "hang":  # stuck deaf to signals in a planner given 0.3 s
        import time

        from eval.execution.whereabouts import WatchedTimer

        with WatchedTimer(whereabouts=where, plan_timeout=0.3).stage("plan"):
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
            time.sleep(60)
    if what != "live":
        os.kill(os.getpid(), getattr(signal, what))
    return os.getpid()


def tell_and_sleep(task: int, path: str) -> None:
    """A pool task that writes its process id to ``path`` and sleeps a minute."""
    import time

    with open(path, "w") as stream:
        stream.write(str(os.getpid()))
    time.sleep(60)


def tell_and_nap(task: int, path: str) -> str:
    """A pool task that writes its process id to ``path``, naps 1.5 s and says so."""
    import time

    with open(path, "w") as stream:
        stream.write(str(os.getpid()))
    time.sleep(1.5)
    return "rested"


def tell_then_finish_late(task: int, path: str) -> None:
    """A pool task that writes its process id to ``path``, then after 20 s ``path``.done."""
    import time

    with open(path, "w") as stream:
        stream.write(str(os.getpid()))
    time.sleep(20)
    with open(path + ".done", "w"):
        pass


def call(task: int, function, *args):
    """A pool task that is ``function(task, *args)``: tasks of different kinds in one pool."""
    return function(task, *args)


def threads(task: int) -> dict[str, str | None]:
    """The thread settings of BLAS and OpenMP this process started with."""
    return {name: os.environ.get(name) for name in THREAD_SETTINGS}


THREAD_SETTINGS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
