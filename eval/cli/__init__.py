"""The ``graspeval`` command: one subcommand per job, flags generated from the config classes."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from eval import configargs
from eval.cli import objects as objects_cli
from eval.errors import EvalError
from graspgen import GraspConfig, GraspError
from mjcf.errors import ObjectError

EXIT_USER_ERROR = 2


class UserError(EvalError):
    """A mistake in the command's input; printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """Reports a usage mistake in one line instead of usage text plus message."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        sys.exit(EXIT_USER_ERROR)


def _plan(args: argparse.Namespace) -> int:
    import graspgen

    config = configargs.config_from_args(args, GraspConfig)
    points = graspgen.load_cloud(args.file)
    back = np.eye(4)  # from the planning frame to the frame the grasp is reported in
    if args.camera_pose:
        points = graspgen.transform_points(_camera_pose(args.camera_pose), points)
    elif args.frame == "camera":
        points, levelled = graspgen.level(points, config)
        back = np.linalg.inv(levelled)
    if args.all:
        grasps = graspgen.plan_candidates(points, method=args.method, config=config)
    else:
        grasps = [graspgen.plan(points, method=args.method, config=config)]
    frame = "camera" if args.frame == "camera" and not args.camera_pose else "world"
    described = [{**g.transformed(back).to_dict(), "frame": frame} for g in grasps]
    print(json.dumps(described if args.all else described[0], indent=2))
    return 0


def _camera_pose(text: str) -> np.ndarray:
    """The camera-to-world pose of ``--camera-pose``: X,Y,Z,QW,QX,QY,QZ or a file of a 4x4."""
    import graspgen

    if Path(text).is_file():
        try:
            pose = np.load(text) if text.endswith(".npy") else np.loadtxt(text, delimiter=None)
            return np.asarray(pose, dtype=float).reshape(4, 4)
        except ValueError as exc:
            raise UserError(f"--camera-pose {text}: not a 4x4 matrix ({exc})") from exc
    values = configargs.parse_value(text, tuple[float, ...], "camera_pose")
    if len(values) != 7:
        raise UserError(
            f"--camera-pose needs X,Y,Z,QW,QX,QY,QZ or a file of a 4x4 matrix, got {text!r}"
        )
    return graspgen.pose_matrix(values[:3], values[3:])


def _planners(_: argparse.Namespace) -> int:
    import graspgen

    for name in graspgen.available_names():
        try:
            planner = graspgen.resolve(name)
        except GraspError as exc:  # an installed plug-in that cannot be imported
            print(f"{name}\tunusable: {exc}")
            continue
        version = planner.version or "unversioned"
        print(f"{name}\t{planner.target}\t{planner.source}\t{version}")
    print("package.module:function\tany function of the planner interface (graspgen.planners)")
    return 0


def _run_config(args: argparse.Namespace):
    """The run config: the --config file's values, then the flags given over them."""
    from eval.config import RunConfig

    base = configargs.load_config_file(args.config, RunConfig) if args.config else None
    return configargs.config_from_args(args, RunConfig, base)


def _add_config_file_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="TOML file of run fields (or a run's manifest.json); flags given override it",
    )


def _run(args: argparse.Namespace) -> int:
    import dataclasses
    from datetime import datetime

    from eval.api import RUN_FILES, evaluate
    from eval.results import markdown

    config = _run_config(args)
    config.check_planner_fields()  # refuse bad planner parameters before any work
    out = Path(config.out or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S"))
    result = evaluate(dataclasses.replace(config, out=str(out)))
    result.write(out)
    print(markdown(result.summary).split("\n## Per ")[0])
    print(f"\nwrote {out}/: {', '.join(RUN_FILES)}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from datetime import datetime

    from eval.results import sweep_markdown
    from eval.studies.sweep import parse_grid, run_sweep

    base = _run_config(args)
    grid = parse_grid(args.grid or [])
    out = Path(base.out or Path("runs") / datetime.now().strftime("sweep-%Y%m%d-%H%M%S"))
    frame = run_sweep(base, grid, out)
    table = sweep_markdown(frame, list(grid))
    (out / "summary.md").write_text(table)
    print(table)
    print(f"wrote {out}/: trials.parquet, points/, sweep.json, summary.md")
    return 0


def _report(args: argparse.Namespace) -> int:

    from eval.reports.report import build_report

    md_path, html_path = build_report(Path(args.folder))
    print(f"wrote {md_path} and {html_path}")
    return 0


def _compare(args: argparse.Namespace) -> int:

    from eval.reports.compare import compare_runs, markdown

    comparison = compare_runs(Path(args.a), Path(args.b))
    print(markdown(comparison), end="")
    if args.json:
        Path(args.json).write_text(json.dumps(comparison, indent=1))
        print(f"wrote {args.json}")
    return 0


def _show(args: argparse.Namespace) -> int:
    import os

    from eval.reports.show import replay, view_live, write_sheet, write_video

    folder = Path(args.folder)
    if args.viewer:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise UserError("--viewer needs a display; this machine has none (drop --viewer)")
        view_live(folder, args.trial, args.method)
        return 0
    if args.fps < 1:
        raise UserError(f"--fps must be at least 1 (got {args.fps})")
    result = replay(folder, args.trial, args.method, args.fps)
    import re

    method = re.sub(r"[^A-Za-z0-9_.-]+", "_", args.method or "")  # a plug-in's name: a:b.c
    stem = f"trial_{args.trial:04d}" + (f"_{method}" if method else "")
    video = write_video(result.frames, folder / "show" / f"{stem}.{args.format}", args.fps)
    sheet = write_sheet(result, folder / "show" / f"{stem}.png", stem)
    print(f"{result.outcome}: wrote {video} ({len(result.frames)} frames) and {sheet}")
    return 0


def _tune(args: argparse.Namespace) -> int:
    from datetime import datetime

    from eval.studies.tune import parse_space, tune

    base = _run_config(args)
    spaces = parse_space(args.param or [])
    out = Path(base.out or Path("runs") / datetime.now().strftime("tune-%Y%m%d-%H%M%S"))
    study = tune(base, spaces, out, args.budget, args.method or base.methods[0], args.storage)
    print(f"best success rate {study.best_value:.3f} with {study.best_params}")
    print(f"wrote {out}/: best.json, study_trials.csv" + ("" if args.storage else ", study.db"))
    return 0


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("graspeval")
    except metadata.PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The full ``graspeval`` parser with every subcommand."""
    parser = _Parser(prog="graspeval", description=__doc__)
    parser.add_argument("--version", action="version", version=f"graspeval {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    plan = commands.add_parser(
        "plan",
        help="plan a grasp on a point cloud file and print it as JSON",
        description="Plan a grasp on a cloud (world frame z up, or a camera's frame with "
        "--frame camera or --camera-pose; metres) and print it as JSON.",
    )
    plan.add_argument("file", help="cloud file: .ply, .pcd, .npy, .xyz, .csv or .txt")
    plan.add_argument(
        "--method",
        default="denoun",
        help="planner: denoun, suzuki, an installed plug-in or package.module:function "
        "(default: denoun)",
    )
    plan.add_argument(
        "--frame",
        choices=("world", "camera"),
        default="world",
        help="the cloud's frame: world (z up, the default) or camera (z forward): levelled on "
        "its dominant plane, the grasp reported back in the camera frame",
    )
    plan.add_argument(
        "--camera-pose",
        metavar="X,Y,Z,QW,QX,QY,QZ|FILE",
        default=None,
        help="camera-to-world pose of a camera-frame cloud (or a .npy/.txt 4x4): the cloud is "
        "moved into the world before planning and the grasp reported there",
    )
    plan.add_argument(
        "--all",
        action="store_true",
        help="print every candidate, preferred first, not only the chosen one",
    )
    configargs.add_config_flags(plan, GraspConfig, "planner parameters")
    plan.set_defaults(handler=_plan)
    objects_cli.add_parser(commands)

    planners = commands.add_parser(
        "planners",
        help="list the planners a run can name",
        description="The built-in planners and those installed in the entry-point group "
        "graspeval.planners; any package.module:function can be named as well.",
    )
    planners.set_defaults(handler=_planners)

    from eval.config import RunConfig

    run = commands.add_parser(
        "run",
        help="run the paper's stability protocol and write the results",
        description="Randomised grasp trials (the paper's protocol by default: 5 objects x 3 poses "
        "x 5 repetitions x 2 methods on the cpu backend); writes trials.parquet, summary.json, "
        "summary.md, failure_rates.png and manifest.json.",
    )
    _add_config_file_flag(run)
    configargs.add_config_flags(run, RunConfig, "run parameters")
    run.set_defaults(handler=_run)

    sweep = commands.add_parser(
        "sweep",
        help="run the protocol at every point of a grid of run fields, resumably",
        description="Every combination of the --grid values, each on the same randomised "
        "trials; re-running with the same --out resumes where it stopped.",
    )
    sweep.add_argument(
        "--grid",
        action="append",
        metavar="NAME=V1,V2,...",
        help="a run field and its values (repeat for more fields), e.g. --grid h=0.2,0.25",
    )
    _add_config_file_flag(sweep)
    configargs.add_config_flags(sweep, RunConfig, "run parameters (the base of every point)")
    sweep.set_defaults(handler=_sweep)

    report = commands.add_parser(
        "report", help="Markdown and self-contained HTML report of a run or sweep folder"
    )
    report.add_argument("folder", help="a folder written by graspeval run or sweep")
    report.set_defaults(handler=_report)

    compare = commands.add_parser(
        "compare",
        help="two runs of the same trials row by row: same grasp, same outcome, success rates",
    )
    compare.add_argument("a", help="the reference run's folder (e.g. the cpu backend's)")
    compare.add_argument("b", help="the run compared with it (e.g. the mjx backend's)")
    compare.add_argument("--json", default=None, help="also write the comparison to this file")
    compare.set_defaults(handler=_compare)

    tune = commands.add_parser(
        "tune",
        help="Optuna study over run fields maximising a method's success rate (resumable)",
        description="Each study trial runs the protocol on the same randomised trials with one "
        "parameter set; the study lives in OUT/study.db (or --storage) and resumes.",
    )
    tune.add_argument(
        "--param",
        action="append",
        metavar="NAME=LO:HI|A,B",
        help="a tuned run field: a range (float/int) or choices; repeat for more",
    )
    tune.add_argument("--budget", type=int, default=20, help="study trials in all (default 20)")
    tune.add_argument("--method", default=None, help="method to maximise (default: the first)")
    tune.add_argument("--storage", default=None, help="Optuna storage URL (default: SQLite in OUT)")
    _add_config_file_flag(tune)
    configargs.add_config_flags(tune, RunConfig, "run parameters (fixed for every study trial)")
    tune.set_defaults(handler=_tune)

    show = commands.add_parser("show", help="replay one trial of a run as a video and a PNG sheet")
    show.add_argument("folder", help="a folder written by graspeval run")
    show.add_argument("--trial", type=int, required=True, help="trial number (column 'trial')")
    show.add_argument("--method", default=None, help="which method's row (default: the first)")
    show.add_argument("--format", choices=("mp4", "gif"), default="mp4", help="video format")
    show.add_argument(
        "--fps", type=int, default=25, help="video frames per simulated second (fewer: smaller)"
    )
    show.add_argument("--viewer", action="store_true", help="replay in mujoco.viewer instead")
    show.set_defaults(handler=_show)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        return handler(args)
    except (EvalError, GraspError, ObjectError) as exc:
        sys.stderr.write(f"graspeval {args.command}: error: {exc}\n")
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        sys.stderr.write("graspeval: interrupted\n")
        return 130
    except BrokenPipeError:  # output piped into a reader that stopped (| head): not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - Python flushes stdout at exit
        return 0


if __name__ == "__main__":
    sys.exit(main())
