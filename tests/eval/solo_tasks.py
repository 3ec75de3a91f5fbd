"""Module-level functions a spawned ``SoloWorker`` can import, for its tests."""

from __future__ import annotations

import os
import signal

_whereabouts = []


def keep(whereabouts) -> None:
    """The solo process's initializer: keeps its whereabouts."""
    whereabouts.claim()
    _whereabouts.append(whereabouts)


def work(what: str, stage: str = "plan"):
    """Returns the process id (``child``: its child's), raises, or dies of ``what`` in
    ``stage``."""
    where = _whereabouts[0]
    where.task(0)
    where.trial(0)
    where.enter(stage)
    if what == "raise":
        raise KeyError("a bug in the task")
    if what == "child":  # a process of its own, as CoACD's decomposition starts
        from mjcf.child import in_child

        return in_child(os.getpid, (), 30, "a child")
    if what != "live":
        os.kill(os.getpid(), getattr(signal, what))
    return os.getpid()
