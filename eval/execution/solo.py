"""One worker process of its own, for tasks whose process may die: the death is then that task's
alone, told with its signal and the stage the process was in."""

from __future__ import annotations

import contextlib
import multiprocessing
from collections.abc import Callable
from dataclasses import dataclass

from eval.execution.whereabouts import Whereabouts, start_worker
from eval.threads import one_thread_each
from mjcf.child import exit_cause


@dataclass(frozen=True)
class Death:
    """A worker process that died: its exit code and the stage it was in."""

    exitcode: int | None
    stage: str

    @property
    def cause(self) -> str:
        """The signal that killed it (``SIGSEGV``; ``SIGKILL`` is what the OOM killer sends), or
        its exit status."""
        return exit_cause(self.exitcode)


def _serve(connection, whereabouts: Whereabouts, initializer: Callable, initargs: tuple, work):
    """The solo process: ``work(*task)`` for each task it is sent, until ``None``."""
    start_worker(initializer, *initargs, whereabouts)
    while (task := _receive(connection)) is not None:
        try:
            connection.send((True, work(*task)))
        except Exception as error:  # raised again in the parent, as a pool's future would
            connection.send((False, error))


def _receive(connection):
    """The next task, or ``None`` once the parent has said so or died."""
    try:
        return connection.recv()
    except EOFError:
        return None


class SoloWorker:
    """One spawned process that runs tasks one at a time, so a death is its task's alone; it is
    started again for the next task after one.

    Args:
        initializer: run in the process first, with ``initargs`` and its ``Whereabouts``.
        work: a module-level function, called with each task's arguments.
    """

    def __init__(self, initializer: Callable, initargs: tuple, work: Callable) -> None:
        self._initializer, self._initargs, self._work = initializer, initargs, work
        self._process = None

    def _start(self) -> None:
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._whereabouts = Whereabouts(1)
        arguments = (child, self._whereabouts, self._initializer, self._initargs, self._work)
        # not a daemon: what it runs may start processes of its own (CoACD's child)
        self._process = context.Process(target=_serve, args=arguments)
        with one_thread_each():
            self._process.start()
        child.close()

    def run(self, *task) -> object | Death:
        """``work(*task)``'s result, or the ``Death`` of the process running it.

        Raises:
            Exception: what ``work`` raised.
        """
        if self._process is None:
            self._start()
        self._connection.send(task)
        try:
            finished, value = self._connection.recv()
        except EOFError:
            self._process.join()
            where = list(self._whereabouts.read().values())
            death = Death(self._process.exitcode, where[0][1] if where else "start")
            self._process = None
            return death
        if not finished:
            raise value
        return value

    def close(self) -> None:
        """Ends the process, if one runs."""
        if self._process is not None:
            with contextlib.suppress(OSError):  # it may have died since its last task
                self._connection.send(None)
            self._process.join(timeout=10)
            if self._process.is_alive():
                self._process.kill()
            self._process = None
