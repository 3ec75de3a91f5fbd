"""A time limit on one planner call, so a planner that hangs (an endless loop, a deadlocked
runtime, a socket that never answers) ends its own trial instead of the run.

Two layers: ``plan_time_limit`` interrupts the call in Python (``SIGALRM`` in the main thread,
an exception set into any other thread, and on Windows) when the limit is reached, which the run
records as the trial's ``planner_error``; a call stuck inside C code does
not see that signal, so in a worker process ``Watchdog`` ends the process a grace period later,
which the run then handles as a death in the planner (``eval.execution.worker_deaths``; on Ray,
as a worker that died, once Ray's retries are spent).
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from eval.errors import PlannerTimeoutError
from eval.timer import Timer

PLAN_TIMEOUT = "the planner took longer than"  # how a timed-out row's detail begins
HANG_GRACE = 10.0  # at most this long past the limit (or the limit again) before a worker
# stuck in C code is ended: Python code interrupted in a long NumPy call unwinds when it returns
TIMEOUTS_BEFORE_STOP = 10  # trials a planner runs past the limit on before the run stops


class PlanTimeout(BaseException):
    """Raised in the planner's thread when its call has run past the limit (not an
    ``Exception``: a planner's ``except Exception`` must not swallow it)."""

    def __init__(self, seconds: float) -> None:
        super().__init__(seconds)
        self.seconds = seconds

    @property
    def detail(self) -> str:
        """The row's detail."""
        return f"{PLAN_TIMEOUT} {self.seconds:g} s (--plan-timeout)"


def _can_signal() -> bool:
    """Signals reach only the main thread, and Windows has no ``SIGALRM``."""
    return hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()


@contextmanager
def plan_time_limit(seconds: float) -> Iterator[None]:
    """Raises ``PlanTimeout`` in the block once it has run ``seconds`` (0: no limit)."""
    if not seconds:
        yield
    elif _can_signal():
        with _alarm(seconds):
            yield
    else:
        with _thread_alarm(seconds):
            yield


@contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    def expire(signum: int, frame: object) -> None:
        raise PlanTimeout(seconds)

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@contextmanager
def _thread_alarm(seconds: float) -> Iterator[None]:
    """A timer thread sets ``PlanTimeout`` into this thread (CPython raises it at the thread's
    next bytecode, as a signal handler's would be); a lock keeps it from landing after the
    block has ended."""
    target, lock, state = threading.get_ident(), threading.Lock(), {"ended": False, "set": False}
    # The exception is given as a class, so its seconds are a subclass's defaults.
    expired = type(PlanTimeout.__name__, (PlanTimeout,), {"__init__": _with_seconds(seconds)})

    def expire() -> None:
        with lock:
            if not state["ended"]:
                state["set"] = _raise_in(target, expired)

    try:
        with _timer(seconds, expire):
            yield
    finally:
        with lock:
            state["ended"] = True
            if state["set"]:
                _raise_in(target, None)  # one not raised yet is withdrawn


@contextmanager
def _timer(seconds: float, call: Callable[[], None]) -> Iterator[None]:
    """Calls ``call`` in a thread of its own once the block has run ``seconds``."""
    timer = threading.Timer(seconds, call)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def _with_seconds(seconds: float) -> Callable[[PlanTimeout], None]:
    def init(self: PlanTimeout) -> None:
        PlanTimeout.__init__(self, seconds)

    return init


def _raise_in(thread_id: int, exception: type[BaseException] | None) -> bool:
    """Sets ``exception`` pending in the thread (``None`` withdraws a pending one)."""
    return (
        ctypes.pythonapi.PyThreadState_SetAsyncExc(
            ctypes.c_ulong(thread_id), ctypes.py_object(exception) if exception else None
        )
        == 1
    )


class Watchdog:
    """Ends this process when a block runs past its limit by as long again, at most
    ``HANG_GRACE`` seconds (a planner stuck in C code, deaf to ``plan_time_limit``), after calling
    ``noting`` so that whoever watches the process knows why it died.

    Args:
        noting: called in the watchdog's thread just before the process is ended.
    """

    def __init__(self, noting: Callable[[], None]) -> None:
        self._noting = noting

    @contextmanager
    def watch(self, seconds: float) -> Iterator[None]:
        """Watches the block (0: not at all)."""
        if not seconds:
            yield
            return
        with _timer(seconds + min(seconds, HANG_GRACE), self._end):
            yield

    def _end(self) -> None:
        self._noting()
        os.kill(os.getpid(), signal.SIGKILL)


@dataclass
class WatchdogTimer(Timer):
    """A worker's timer whose ``plan`` stage a ``Watchdog`` watches, so that a planner stuck past
    ``plan_timeout`` ends the process instead of hanging it.

    Attributes:
        plan_timeout: the run's limit on one planner call (0: none).
    """

    plan_timeout: float = 0.0

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Times the block as ``name`` (see ``Timer.stage``), watched if it is the planner's."""
        limit = self.plan_timeout if name == "plan" else 0.0
        with Watchdog(self.hung).watch(limit), super().stage(name):
            yield

    def hung(self) -> None:
        """Called just before the watchdog ends the process: nothing to note where nobody
        reads why a process died (a Ray task's)."""


def count_timeouts(rows: list[dict], counts: dict[str, int], seconds: float) -> None:
    """Adds the planner time-outs among ``rows`` to ``counts`` (per method).

    Raises:
        PlannerTimeoutError: a method has run past the limit of ``seconds`` on
            ``TIMEOUTS_BEFORE_STOP`` trials.
    """
    for row in rows:
        if row.get("planner_error") and row["detail"].startswith(PLAN_TIMEOUT):
            counts[row["method"]] = counts.get(row["method"], 0) + 1
            if counts[row["method"]] >= TIMEOUTS_BEFORE_STOP:
                raise PlannerTimeoutError(
                    f"planner {row['method']} took longer than {seconds:g} s on "
                    f"{counts[row['method']]} trials (the last: object {row['object']}'s trial "
                    f"{row['trial']}); mend it, raise --plan-timeout (0: no limit) or leave it "
                    "out of --methods"
                )
