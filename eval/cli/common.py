"""What the subcommands share: the one-line error parser, the user error, run configs from
flags and files, and the default output folder."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import NoReturn

from eval import configargs
from eval.errors import EvalError

EXIT_USER_ERROR = 2


class UserError(EvalError):
    """A mistake in the command's input; printed as one line, exit code 2."""


# A number, or a comma-separated list of them, that starts with a minus sign: a value such as
# ``--crop -0.1,-0.3,0,0.9,0.3,0.5``, which argparse would otherwise take for an unknown option
# (it knows only single negative numbers) and refuse with "expected one argument".
_UNSIGNED = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
_NEGATIVE_NUMBERS = re.compile(rf"^-{_UNSIGNED}(,[-+]?{_UNSIGNED})*$")


class Parser(argparse.ArgumentParser):
    """Reports a usage mistake in one line instead of usage text plus message, reads a value
    list that starts with a negative number as a value, and takes no abbreviated flag (``plan
    --h 0.3`` was ``--help``: usage printed, exit 0, no grasp)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, allow_abbrev=False, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBERS

    def error(self, message: str) -> NoReturn:
        typo = _INVALID_CHOICE.search(message)
        if typo is not None:  # a subcommand's name mistyped: say which was meant
            choices = [choice.strip(" '") for choice in typo["choices"].split(",")]
            message = f"{message}{configargs.did_you_mean(typo['given'], choices)}"
        _refuse(self.prog, message)

    def parse_known_args(self, args=None, namespace=None):
        """Notes on the namespace which (sub)command's parser met arguments it does not know,
        so that the refusal names it (``graspeval report: ...``, not ``graspeval: ...``)."""
        namespace, extras = super().parse_known_args(args, namespace)
        if extras:
            vars(namespace).setdefault(_UNKNOWN_TO, self.prog)
        return namespace, extras

    def parse_args(self, args=None, namespace=None):
        namespace, extras = self.parse_known_args(args, namespace)
        prog = vars(namespace).pop(_UNKNOWN_TO, self.prog)
        if extras:
            _refuse(prog, f"unrecognized arguments: {' '.join(extras)}")
        return namespace


_INVALID_CHOICE = re.compile(
    r"invalid choice: '(?P<given>[^']*)' \(choose from (?P<choices>[^)]*)\)"
)
_UNKNOWN_TO = "_graspeval_unknown_to"  # namespace key: the parser that met unknown arguments


def _refuse(prog: str, message: str) -> NoReturn:
    sys.stderr.write(f"{prog}: error: {message} (see --help)\n")
    sys.exit(EXIT_USER_ERROR)


# ``--crop`` (plan's name) for the six crop fields of a run, in its order.
CROP_FIELDS = tuple(f"crop_{axis}_{end}" for end in ("min", "max") for axis in "xyz")


def add_command(
    commands: argparse._SubParsersAction, name: str, handler, summary: str, description: str
) -> argparse.ArgumentParser:
    """A subcommand: its one-line ``summary`` in ``graspeval --help``, its ``description`` in
    its own, and the function that runs it."""
    parser = commands.add_parser(name, help=summary, description=description)
    set_handler(parser, handler)
    return parser


def set_handler(parser: argparse.ArgumentParser, handler) -> None:
    """``handler`` runs what ``parser`` parsed; its refusals are named by the parser's ``prog``
    (``graspeval objects build``), the deepest subcommand's where one nests in another."""
    parser.set_defaults(handler=handler, command_prog=parser.prog)


def run_config(args: argparse.Namespace):
    """The run config: the --config file's values, then the flags given over them."""
    import dataclasses

    from eval.config import RunConfig

    base = configargs.load_config_file(args.config, RunConfig) if args.config else None
    config = configargs.config_from_args(args, RunConfig, base)
    if getattr(args, "crop", None) is not None:
        box = configargs.parse_value(args.crop, tuple[float, ...], "crop")
        if len(box) != len(CROP_FIELDS):
            raise UserError(f"--crop needs XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX, got {args.crop!r}")
        config = dataclasses.replace(config, **dict(zip(CROP_FIELDS, box, strict=True)))
    return config


def run_flag_sections() -> dict[str, tuple[str, ...]]:
    """The sections of the run's flags in ``--help``, a concept each; every run field is in
    one."""
    from eval.config import PLANNER_FIELDS

    return {
        "objects": ("objects", "scale", "mass"),
        "trials": ("poses", "reps", "methods", "seed"),
        "where and how it runs": (
            "backend", "out", "workers", "decompose_timeout", "plan_timeout", "ray",
        ),
        "mjx backend": (
            "mjx_impl", "mjx_chunk", "mjx_contacts", "mjx_graph_mode", "mjx_streams",
            "mjx_pool", "mjx_objects_per_structure",
        ),
        "cell and camera": ("gripper", "noise"),
        "planner": ("h", *CROP_FIELDS, "axis_rule", "centroid_correction", *PLANNER_FIELDS),
        "grasp and contact physics": (
            "tool_point", "close_effort", "hold_force", "friction", "friction_scale",
        ),
        "per-trial uncertainty": (
            "camera_jitter", "mass_jitter", "friction_jitter", "softness_jitter", "hold_jitter",
        ),
    }  # fmt: skip


def add_run_flags(parser: argparse.ArgumentParser, title: str) -> None:
    """``--config FILE`` and one flag per run field (imports the run's config classes)."""
    from eval.config import RunConfig

    parser.add_argument(
        "--config",
        metavar="FILE",
        help="TOML file of run fields (or a run's manifest.json); flags given override it",
    )
    parser.add_argument(
        "--crop",
        metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
        default=None,
        help="the workspace box at once, as plan takes it (sets the six --crop-* fields)",
    )
    configargs.add_config_flags(parser, RunConfig, title, run_flag_sections())


def out_folder(config, prefix: str) -> Path:
    """``--out``, or ``runs/<prefix><timestamp>``, checked writable before any work (a run that
    could not write its rows would be lost at its end).

    Raises:
        UserError: the folder cannot be created or written, with the system's reason.
    """
    from datetime import datetime

    out = Path(config.out or Path("runs") / datetime.now().strftime(f"{prefix}%Y%m%d-%H%M%S"))
    return writable_folder(out, "--out")


def writable_folder(folder: Path, flag: str) -> Path:
    """``folder``, checked that it can be made and written in. Nothing is left behind: the
    folders made to check are removed, so a command refused later leaves none.

    Raises:
        UserError: naming ``flag``, the folder and the system's reason.
    """
    import tempfile

    from eval.results.files import file_in_the_way, missing_folders

    missing = missing_folders(folder)
    file = file_in_the_way(folder)
    if file is not None:
        raise UserError(f"{flag} {folder}: {file} is a file; give a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise UserError(f"{flag} {folder}: cannot write there ({error.strerror})") from None
    finally:
        for path in missing:  # deepest first
            if path.is_dir():
                path.rmdir()
    return folder
