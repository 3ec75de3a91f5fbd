"""Work in a child process: its value, its error, its death and its time-out, each told apart."""

from __future__ import annotations

import os
import signal
import time

import pytest

from mjcf.child import exit_cause, in_child
from mjcf.errors import ObjectError


def _add(a: int, b: int) -> int:
    return a + b


def _raise() -> None:
    raise KeyError("no such part")


def _die(signal_number: int) -> None:
    os.kill(os.getpid(), signal_number)


def test_the_value_comes_back_and_an_error_is_named():
    assert in_child(_add, (2, 3), 30, "adding") == 5
    with pytest.raises(ObjectError, match=r"^adding failed \(KeyError: 'no such part'\)$"):
        in_child(_raise, (), 30, "adding")


@pytest.mark.parametrize("number", [signal.SIGSEGV, signal.SIGKILL])
def test_a_crash_is_told_by_its_signal_not_as_a_time_out(number):
    with pytest.raises(ObjectError, match=rf"^CoACD crashed \({signal.Signals(number).name}\)$"):
        in_child(_die, (number,), 300, "CoACD")


def test_a_child_past_its_time_out_is_killed():
    with pytest.raises(ObjectError, match=r"^CoACD took more than 0.2 s; raise --decompose"):
        in_child(time.sleep, (60,), 0.2, "CoACD")


def test_an_exit_status_is_not_read_as_a_signal():
    assert exit_cause(-signal.SIGSEGV) == "SIGSEGV"
    assert exit_cause(3) == "exit status 3"


def test_a_child_whose_asker_has_died_ends_quietly():
    import multiprocessing

    from mjcf import child

    receiving, sending = multiprocessing.Pipe(duplex=False)
    receiving.close()  # the asking process is gone
    child._send(sending, _add, (1, 2))  # no BrokenPipeError traceback on the run's stderr
