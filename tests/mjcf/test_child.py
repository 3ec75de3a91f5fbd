"""Work in a child process: its value, its error, its death and its time-out, each told apart."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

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


def _sleep_noting_pid(noted: str) -> None:
    Path(noted).write_text(str(os.getpid()))
    time.sleep(300)


def _ask_for_a_sleeper(noted: str) -> None:
    in_child(_sleep_noting_pid, (noted,), 300, "a sleeper")


def _running(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead and not yet reaped, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes in /proc")
def test_a_child_whose_asker_is_killed_is_killed_too(tmp_path):
    import multiprocessing

    noted = tmp_path / "pid"
    asker = multiprocessing.get_context("spawn").Process(
        target=_ask_for_a_sleeper, args=(str(noted),)
    )
    asker.start()
    while asker.is_alive() and not (noted.exists() and noted.read_text()):
        time.sleep(0.05)
    sleeper = int(noted.read_text())
    assert _running(sleeper)
    os.kill(asker.pid, signal.SIGKILL)  # as the OOM killer ends a worker building an object
    asker.join()
    waited = time.monotonic()
    while _running(sleeper) and time.monotonic() - waited < 60:  # it would sleep 300 s
        time.sleep(0.1)
    assert not _running(sleeper)


def test_a_child_whose_asker_has_died_ends_quietly():
    import multiprocessing

    from mjcf import child

    receiving, sending = multiprocessing.Pipe(duplex=False)
    receiving.close()  # the asking process is gone
    child._send(sending, _add, (1, 2))  # no BrokenPipeError traceback on the run's stderr
