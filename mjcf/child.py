"""Work run in a child process that may hang or crash (CoACD on a bad mesh), so that neither
takes the process that asked for it."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import select
import signal
import threading
from collections.abc import Callable

from mjcf.errors import ObjectError


def in_child(function: Callable, args: tuple, timeout: float, what: str):
    """``function(*args)`` in a child process, killed after ``timeout`` seconds. The child forks
    from a fork server (safe beside threads, ~30 ms a child once it runs).

    Raises:
        ObjectError: it took longer, raised (the exception named) or died (the signal named).
    """
    context = multiprocessing.get_context("forkserver")
    receiving, sending = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(sending, function, args), daemon=True)
    child.start()
    sending.close()  # the child's end: closed here, so the child's death reads as EOF
    try:
        if not receiving.poll(timeout):
            raise ObjectError(
                f"{what} took more than {timeout:g} s; raise --decompose-timeout or simplify "
                "the mesh"
            )
        try:
            finished, value = receiving.recv()
        except EOFError:
            child.join()
            raise ObjectError(f"{what} crashed ({exit_cause(child.exitcode)})") from None
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        receiving.close()
    if not finished:  # its own error, pickled back from the child
        raise ObjectError(f"{what} failed ({type(value).__name__}: {value})") from value
    return value


def _child(connection, function: Callable, args: tuple) -> None:
    _end_with_asker(connection)
    _send(connection, function, args)


def _end_with_asker(connection) -> None:
    """Ends this child as soon as the process that asked for it dies (a worker the OOM killer
    chose), which left CoACD running to its end for nobody: the asker's end of the pipe then
    closes, which ``poll`` tells on ours. CoACD is called through ctypes, which lets this thread
    run beside it."""
    if not hasattr(select, "poll"):  # Windows: the child ends at its own end
        return

    def watch() -> None:
        poller = select.poll()
        poller.register(connection.fileno(), 0)  # errors only: the reader is gone
        poller.poll()
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, daemon=True).start()


def _send(connection, function: Callable, args: tuple) -> None:
    try:
        message = (True, function(*args))
    except Exception as error:
        message = (False, error)
    with contextlib.suppress(OSError):  # the process that asked has died: nobody reads it
        connection.send(message)


def exit_cause(exitcode: int | None) -> str:
    """The signal that ended a process (``SIGSEGV``), or its exit status."""
    if exitcode is not None and exitcode < 0:
        try:
            return signal.Signals(-exitcode).name
        except ValueError:
            return f"signal {-exitcode}"
    return f"exit status {exitcode}"
