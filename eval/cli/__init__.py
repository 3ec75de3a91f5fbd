"""The ``graspeval`` command: one subcommand per job, flags generated from the config classes.

Only the chosen subcommand's flags are built (they need its config classes, whose imports take
a second): ``graspeval --help`` and a command's ``--help`` start without them.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Container, Iterator, Sequence

from eval.cli import objects, plan, reports, runs
from eval.cli.common import EXIT_USER_ERROR, Parser, UserError
from eval.errors import EvalError
from graspgen.errors import GraspError
from mjcf.errors import ObjectError

__all__ = ["EXIT_USER_ERROR", "UserError", "build_parser", "console", "main"]

_GROUPS = (plan, objects, runs, reports)  # each adds its subcommands, in --help's order


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on ``SIGTERM`` (a scheduler's time limit, ``kill``): the run
    stops as on Ctrl-C, its rows kept and its workers ended, instead of dying where it stands."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


@contextlib.contextmanager
def _stopped_by_sigterm() -> Iterator[None]:
    """``SIGTERM`` raises ``Terminated`` in the block (the main thread's only; the handler
    before it restored after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


class _Everything:
    """``flags_for`` that holds every command."""

    def __contains__(self, _: object) -> bool:
        return True


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("graspeval")
    except metadata.PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def build_parser(flags_for: Container[str] | None = None) -> argparse.ArgumentParser:
    """The ``graspeval`` parser; the flags of the subcommands in ``flags_for`` (default: all)."""
    parser = Parser(
        prog="graspeval",
        description="Evaluate grasp planners (Denoun et al.'s, its baseline, your own) in MuJoCo: "
        "randomised stability trials, sweeps, tuning, reports. One subcommand per job.",
    )
    parser.add_argument("--version", action="version", version=f"graspeval {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in _GROUPS:
        group.add_parsers(commands, _Everything() if flags_for is None else flags_for)
    return parser


def _command(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option)."""
    return next((word for word in argv if not word.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser({_command(argv)}).parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        with _stopped_by_sigterm():
            return handler(args)
    except (EvalError, GraspError, ObjectError) as exc:
        sys.stderr.write(f"{args.command_prog}: error: {exc}\n")
        return EXIT_USER_ERROR
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):  # mujoco refuses the variable's value at its import
            raise
        sys.stderr.write(f"{args.command_prog}: error: {exc} (egl renders off-screen)\n")
        return EXIT_USER_ERROR
    except Terminated:
        sys.stderr.write("graspeval: terminated (SIGTERM)\n")
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        sys.stderr.write("graspeval: interrupted\n")
        return 130
    except BrokenPipeError:  # output piped into a reader that stopped (| head): not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - Python flushes stdout at exit
        return 0


def console() -> None:
    """The ``graspeval`` command: ``main``, then the process ends as Python's exit would end it
    (threads joined, exit handlers run, output flushed) but without the interpreter's teardown,
    which with MuJoCo Warp and JAX loaded took 2 to 2.5 s on this VM and 3.5 s on an H100 host
    after every file of a run was written."""
    code = main()
    main_thread = threading.main_thread()
    if any(t is not main_thread and not t.daemon for t in threading.enumerate()):
        sys.exit(code)  # Python's exit waits for them
    atexit._run_exitfuncs()  # what Python's exit runs before the teardown
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a reader gone, a stream closed
            stream.flush()
    os._exit(code)


if __name__ == "__main__":
    console()
