"""The console script ends the process as Python's exit would (exit handlers run, threads
waited for, piped output flushed, the exit code kept), only without the interpreter's teardown."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from eval.cli import EXIT_USER_ERROR

SCRIPT = textwrap.dedent(
    """
    import atexit, sys, threading, time
    import eval.cli as cli
    atexit.register(print, "exit handler ran")
    returned, command = threading.Event(), cli.main
    def main():
        code = command()
        returned.set()
        return code
    cli.main = main
    def late():  # still running when the command has returned
        returned.wait()
        time.sleep(0.2)
        print("thread done")
    if sys.argv[1] == "thread":
        threading.Thread(target=late).start()
    sys.argv = ["graspeval", *sys.argv[2:]]
    cli.console()
    """
)


def _console(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-c", SCRIPT, *args]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # piped: buffered
    return subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)


def test_piped_output_arrives_and_the_exit_handlers_run():
    done = _console("plain", "planners")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert any(line.startswith("denoun") for line in lines)  # the listing, flushed
    assert lines[-1] == "exit handler ran"


def test_a_user_error_keeps_its_exit_code_and_message():
    done = _console("plain", "run", "--reps", "0")
    assert done.returncode == EXIT_USER_ERROR
    assert done.stderr.startswith("graspeval run: error:") and "reps" in done.stderr
    assert done.stdout.splitlines()[-1] == "exit handler ran"


def test_a_thread_still_running_is_waited_for():
    done = _console("thread", "planners")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-2:] == ["thread done", "exit handler ran"]
